//! Algorithm 4 of \[Photogrammetry\] §4.3.4: the as-built height of a column from its confined points.
//!
//! [`height_seed`] is the seed's rule exactly: counts T_i of the P0 shell in 10 mm slices from the base, and
//! the first slice with T_i < ε·T_{i−1} (ε = 0.8) ends the column at H = h_{i−1}. On a laser scan a slice
//! of 10 mm holds a few points or none (a mast 15 m away puts its rows 5–7 cm apart), so the rule stops at
//! the first gap; and formwork around the newest lift hides the shell there.
//!
//! [`height_robust`] keeps the ratio but applies it to densities over windows of many slices, and takes
//! the top face: the points inside the column's footprint, shrunk by a margin, form a horizontal surface at
//! the concrete's top whatever hides the sides (formwork, scaffolding, a worker) — its trimmed mean height is H,
//! provided a body stands under it (shell points, or formwork around a fresh lift), which a worker standing
//! where a column will rise does not.

use super::{Confinement, Shells};

/// Settings of both height rules.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeightConfig {
    /// Slice height, m (the seed's 10 mm).
    pub step_m: f64,
    /// Stopping ratio ε (the seed's 0.8).
    pub epsilon: f64,
    /// Window of the robust rule's densities, m (default 0.30: five rows of a mast 15 m away).
    pub window_m: f64,
    /// Points a window must hold to count as column, not noise (default 6).
    pub min_window_points: usize,
    /// The footprint is shrunk by this much for the top face, m (default 0.04: 4σ of a 10 mm scanner).
    pub top_margin_m: f64,
    /// Height of the band the top face is gathered in, m (default 0.06).
    pub top_band_m: f64,
    /// Points the top face needs (default 6).
    pub min_top_points: usize,
    /// Heights below this count as not started, m (default 0.05).
    pub min_height_m: f64,
    /// A top face needs this many points of a body below it — the shell above 0.1 m, or formwork just
    /// outside it (default 6): a worker standing where a column will rise has neither.
    pub min_support_points: usize,
    /// The least σ a top face's points are taken to have, m (default 0.003: a 10 mm scanner's range noise
    /// seen 15° above grazing; the MAD of the five points of a face glimpsed behind other columns says 1 mm
    /// by chance, and the fused height then trusted it).
    pub min_point_sigma_m: f64,
}

impl Default for HeightConfig {
    fn default() -> Self {
        Self {
            step_m: 0.01,
            epsilon: 0.8,
            window_m: 0.30,
            min_window_points: 6,
            top_margin_m: 0.04,
            top_band_m: 0.06,
            min_top_points: 6,
            min_height_m: 0.05,
            min_support_points: 6,
            min_point_sigma_m: 0.003,
        }
    }
}

/// Which rule gave a height.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightMethod {
    /// The seed's density scan.
    Seed,
    /// The windowed density scan of the shell (no top face seen).
    Shell,
    /// The top face.
    TopFace,
    /// Nothing above `min_height_m`: not started.
    None,
    /// Nothing of the column, nor the ground in its footprint, was seen ([`seen`]), or its newest lift is
    /// hidden in formwork with no top face seen: no measurement.
    Unseen,
}

/// A measured height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightEstimate {
    /// Height above the base, m (0 when not started).
    pub height_m: f64,
    /// How it was found.
    pub method: HeightMethod,
    /// Points of the P0 shell below the height.
    pub shell_points: usize,
    /// Points of the top face (0 unless `method` is `TopFace`).
    pub top_points: usize,
    /// Standard error of `height_m`, m: of a top face, its points' robust σ (at least
    /// `min_point_sigma_m`) / √points; of a shell rule, one slice; NaN when nothing was measured.
    pub sigma_m: f64,
}

/// Counts of `z` in slices `[k·step, (k+1)·step)` for `k < n`.
fn slice_counts(z: impl Iterator<Item = f64>, step_m: f64, n: usize) -> Vec<usize> {
    let mut counts = vec![0usize; n];
    for z in z {
        let k = (z / step_m).floor();
        if k >= 0.0 && (k as usize) < n {
            counts[k as usize] += 1;
        }
    }
    counts
}

fn slices_up_to(top_m: f64, step_m: f64) -> usize {
    ((top_m / step_m).ceil().max(0.0) as usize) + 2
}

/// The seed's Algorithm 4 on the P0 shell (column frame), scanning up to `max_height_m`: T_i counted at
/// h_i = i·step; at the first i ≥ 1 with T_i < ε·T_{i−1}, H = h_{i−1}. `None` without shell points.
pub fn height_seed(p0: &[[f64; 3]], max_height_m: f64, config: &HeightConfig) -> Option<f64> {
    if p0.is_empty() || config.step_m <= 0.0 {
        return None;
    }
    let n = slices_up_to(max_height_m, config.step_m);
    let t = slice_counts(p0.iter().map(|p| p[2]), config.step_m, n);
    let stop = (1..n).find(|&i| (t[i] as f64) < config.epsilon * t[i - 1] as f64);
    Some((stop.unwrap_or(n) - 1) as f64 * config.step_m)
}

/// The top of the shell by the seed's ratio on windowed densities, from the top down: the highest boundary
/// whose window below holds at least ε times the median window of the shell (windows of fewer than
/// `min_window_points` left out), and the highest shell point in that window. A laser's rows make single
/// slices full or empty; windows of many rows are steady, and the median ignores a band hidden by clutter.
fn shell_top(p0: &[[f64; 3]], max_height_m: f64, config: &HeightConfig) -> Option<f64> {
    let n = slices_up_to(max_height_m, config.step_m);
    let t = slice_counts(p0.iter().map(|p| p[2]), config.step_m, n);
    let w = ((config.window_m / config.step_m).round() as usize).clamp(1, n);
    let mut prefix = vec![0usize; n + 1];
    for (k, c) in t.iter().enumerate() {
        prefix[k + 1] = prefix[k] + c;
    }
    let window = |end: usize| prefix[end] - prefix[end - w];
    let full: Vec<f64> = (w..=n)
        .map(window)
        .filter(|&c| c >= config.min_window_points)
        .map(|c| c as f64)
        .collect();
    let reference = median(full)?;
    let end = (w..=n)
        .rev()
        .find(|&end| window(end) as f64 >= config.epsilon * reference)?;
    let (lo, hi) = ((end - w) as f64 * config.step_m, end as f64 * config.step_m);
    p0.iter()
        .map(|p| p[2])
        .filter(|z| (lo..hi).contains(z))
        .max_by(f64::total_cmp)
}

/// The median of `v` (empty → `None`).
fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(match v.len() % 2 {
        1 => v[m],
        _ => 0.5 * (v[m - 1] + v[m]),
    })
}

/// The top face: among the confined points inside the footprint shrunk by `top_margin_m`, the highest band
/// of `top_band_m` holding `min_top_points`, and the trimmed mean height of its points.
fn top_face(c: &Confinement, shells: &Shells, config: &HeightConfig) -> Option<(f64, usize, f64)> {
    let inner = super::shells::section_footprint(shells, config.top_margin_m);
    let mut z: Vec<f64> =
        c.p0.iter()
            .chain(&c.p1)
            .filter(|p| inner.footprint_contains(p[0], p[1]))
            .map(|p| p[2])
            .collect();
    z.sort_by(|a, b| b.total_cmp(a));
    let band = config.top_band_m;
    let need = config.min_top_points.max(1);
    let start = (0..z.len()).find(|&i| {
        let j = i + need - 1;
        j < z.len() && z[i] - z[j] <= band
    })?;
    let top = z[start];
    let face: Vec<f64> = z
        .iter()
        .copied()
        .filter(|&v| v <= top && v >= top - band)
        .collect();
    trimmed_mean(face)
}

/// The median of `z`, then twice again over the points within 3 robust σ (1.4826 × MAD, at least 3 mm) of
/// it; the mean of the points that remain, how many, and their robust σ. The trimming drops the band's
/// low tail (side points a grazing ray's noise carried inside the footprint, a formwork rim); the mean of
/// what remains, unlike its median, is not pulled to the few distinct values of a sparse face (on the
/// columns demo: 1 of 818 heights beyond 2 mm/m against 8 with the median).
fn trimmed_mean(z: Vec<f64>) -> Option<(f64, usize, f64)> {
    let mut m = median(z.clone())?;
    let mut inner = z.clone();
    for _ in 0..2 {
        let mad = median(z.iter().map(|v| (v - m).abs()).collect())?;
        let bound = (3.0 * 1.4826 * mad).max(0.003);
        inner = z
            .iter()
            .copied()
            .filter(|v| (v - m).abs() <= bound)
            .collect();
        m = median(inner.clone())?;
    }
    let sigma = 1.4826 * median(inner.iter().map(|v| (v - m).abs()).collect())?;
    let mean = inner.iter().sum::<f64>() / inner.len().max(1) as f64;
    Some((mean, inner.len(), sigma))
}

/// Whether anything of the column was seen: a point inside its footprint (shrunk by `top_margin_m`) at
/// any height — concrete, or the ground where it will stand — or a point of its shell above 0.1 m. Ground
/// just outside the faces is in P0 too, but says nothing about the column.
pub fn seen(c: &Confinement, shells: &Shells, config: &HeightConfig) -> bool {
    let inner = super::shells::section_footprint(shells, config.top_margin_m);
    c.p0.iter().any(|p| p[2] >= 0.1)
        || c.p0
            .iter()
            .chain(&c.p1)
            .any(|p| inner.footprint_contains(p[0], p[1]))
}

/// Whether the ground inside the footprint (shrunk by `top_margin_m`) was seen: a point there below
/// `min_height_m`.
fn ground_seen(c: &Confinement, shells: &Shells, config: &HeightConfig) -> bool {
    let inner = super::shells::section_footprint(shells, config.top_margin_m);
    c.p0.iter()
        .chain(&c.p1)
        .any(|p| p[2] < config.min_height_m && inner.footprint_contains(p[0], p[1]))
}

/// The robust variant of Algorithm 4 (see the module docs): the top face when one is seen, else the
/// windowed shell rule. Heights below `min_height_m` are "not started" (0).
pub fn height_robust(
    c: &Confinement,
    shells: &Shells,
    design_height_m: f64,
    config: &HeightConfig,
) -> HeightEstimate {
    if !seen(c, shells, config) {
        return HeightEstimate {
            height_m: 0.0,
            method: HeightMethod::Unseen,
            shell_points: 0,
            top_points: 0,
            sigma_m: f64::NAN,
        };
    }
    let max_h = design_height_m + config.top_band_m;
    let shell = shell_top(&c.p0, max_h, config);
    let face = top_face(c, shells, config);
    // A top face stands on a body: shell points, or formwork hiding them, below it.
    let face = face.filter(|&(h, _, _)| {
        let below = |p: &&[f64; 3]| p[2] >= 0.1 && p[2] <= h - 0.05;
        c.p0.iter().filter(below).count() + c.ring.iter().filter(below).count()
            >= config.min_support_points
    });
    // Formwork standing above the shell's top hides the newest lift: the shell rule would read the lift
    // below it (1.2–1.5 m low); without a top face there is no measurement.
    let hidden =
        |h: f64| c.ring.iter().filter(|p| p[2] > h + 0.1).count() >= config.min_support_points;
    let shell = shell.filter(|&h| face.is_some() || !hidden(h));
    let (height_m, method, top_points, sigma_m) = match (face, shell) {
        (Some((h, n, sigma)), _) => (
            h,
            HeightMethod::TopFace,
            n,
            sigma.max(config.min_point_sigma_m) / (n.max(1) as f64).sqrt(),
        ),
        (None, Some(h)) => (h, HeightMethod::Shell, 0, config.step_m),
        // Nothing to measure: "not started" needs the ground where the column would stand, else a column
        // hidden behind taller ones (a few stray points of it seen) would read 0.
        (None, None) if !ground_seen(c, shells, config) => {
            return HeightEstimate {
                height_m: 0.0,
                method: HeightMethod::Unseen,
                shell_points: 0,
                top_points: 0,
                sigma_m: f64::NAN,
            }
        }
        (None, None) => (0.0, HeightMethod::None, 0, f64::NAN),
    };
    let height_m = height_m.clamp(0.0, design_height_m);
    if height_m < config.min_height_m {
        return HeightEstimate {
            height_m: 0.0,
            method: HeightMethod::None,
            shell_points: 0,
            top_points: 0,
            sigma_m: f64::NAN,
        };
    }
    HeightEstimate {
        height_m,
        method,
        shell_points: c.p0.iter().filter(|p| p[2] <= height_m).count(),
        top_points,
        sigma_m,
    }
}
