//! One cell of the Bayesian map and the update that composes the rules of [`super::rules`] for one point.

use super::rules::{
    agreement_outvotes, change_persisted, elapsed_s, forget_variance, fuse_height, running_mean,
    stale_measurement_variance, within_gate, within_variance_bound,
};

/// Every layer of one cell, in one 64-byte cache line (a point touches one line, not one per layer).
///
/// A cell with `count == 0` has never been observed: its heights are NaN. The `change_*` fields are the
/// terrain-change detector's candidate surface: the disagreeing points gathered since it began, and the
/// agreeing points fused since then, which vote against it. A cell reset to its candidate takes the
/// intensity of the point that completed it (the candidate keeps no intensity of its own, which keeps the
/// cell in one cache line).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Cell {
    /// Capture time of the newest point fused into the estimate, ns since the Unix epoch (0 if unobserved).
    pub last_update_ns: i64,
    /// Capture time of the candidate's oldest point, ns.
    pub change_first_ns: i64,
    /// Capture time of the candidate's newest point, ns.
    pub change_newest_ns: i64,
    /// Fused height (\[Molaei\] eq 4), m.
    pub height_m: f32,
    /// Variance of the fused height (\[Molaei\] eq 5) as of `last_update_ns`, m².
    pub variance_m2: f32,
    /// Lowest height observed in the cell (every point within the variance bound, gated ones included), m.
    pub min_m: f32,
    /// Highest height observed in the cell, likewise, m.
    pub max_m: f32,
    /// Mean intensity of the points in the estimate (NaN without intensity).
    pub intensity: f32,
    /// Candidate surface height, m.
    pub change_height_m: f32,
    /// Candidate surface variance, m².
    pub change_variance_m2: f32,
    /// Points in the estimate (since the cell was first seen or last reset by a terrain change).
    pub count: u32,
    /// Index of the source of the newest fused point, in the map's source table.
    pub last_source: u16,
    /// Points in the candidate surface (0: no candidate).
    pub change_count: u16,
    /// Agreeing points fused since the candidate began.
    pub change_agree: u16,
    /// Points since the candidate began that agreed with neither it nor the estimate (a third surface).
    pub change_other: u16,
}

impl Cell {
    /// A never-observed cell.
    pub const EMPTY: Cell = Cell {
        last_update_ns: 0,
        change_first_ns: 0,
        change_newest_ns: 0,
        height_m: f32::NAN,
        variance_m2: f32::NAN,
        min_m: f32::NAN,
        max_m: f32::NAN,
        intensity: f32::NAN,
        change_height_m: f32::NAN,
        change_variance_m2: f32::NAN,
        count: 0,
        last_source: 0,
        change_count: 0,
        change_agree: 0,
        change_other: 0,
    };

    /// True once a point has been fused.
    pub fn is_observed(&self) -> bool {
        self.count > 0
    }
}

/// One measured point as the cell sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Height in the site frame, m.
    pub z_m: f32,
    /// Measurement variance from the noise model, m².
    pub variance_m2: f32,
    /// Intensity (NaN if the source has none).
    pub intensity: f32,
    /// Capture time, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Source index in the map's source table.
    pub source: u16,
}

/// The fusion settings in the `f32`/ns form used per point (from [`super::FusionConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellParams {
    /// Forgetting rate q, m²/s.
    pub forget_rate_m2_per_s: f32,
    /// Largest measurement variance fused, m².
    pub max_variance_m2: f32,
    /// Square of the gate in standard deviations.
    pub gate_sigma_sq: f32,
    /// Disagreeing points needed for a terrain change.
    pub change_min_points: u16,
    /// Time the disagreement must span for a terrain change, ns.
    pub change_persist_ns: i64,
}

/// What one point did to its cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum Outcome {
    /// Fused in capture order (forgetting, then eqs 4–5).
    Fused = 0,
    /// Older than the cell's last update: fused with its age-inflated variance.
    FusedStale = 1,
    /// Measurement variance above the bound: not used at all.
    RejectedVariance = 2,
    /// Outside the gate: not fused, gathered as a candidate surface.
    Gated = 3,
    /// Older than the cell's last update and outside the gate: dropped.
    StaleGated = 4,
    /// Completed a persistent disagreement: the cell was reset to the candidate surface.
    Changed = 5,
}

/// Number of [`Outcome`] variants (for counting by index).
pub const OUTCOMES: usize = 6;

/// Updates `cell` with one point. O(1): a few multiplications and at most three divisions.
///
/// In order: the variance bound; a first point initialises the cell; a point older than `last_update_ns`
/// follows the out-of-order rule (fused with the inflated variance of
/// [`stale_measurement_variance`] if it passes the gate, else dropped; it never moves `last_update_ns`,
/// `last_source` or the candidate, so a late frame can not bring an old surface back); otherwise forgetting
/// grows the variance to the point's time, and a point inside the gate and nearer the estimate than a pending
/// candidate is fused (eqs 4–5) and votes against a candidate begun no later than itself (clearing it once
/// [`agreement_outvotes`]), while a point outside the gate, or nearer the candidate (so a step smaller than
/// the gate, which eqs 4–5 alone would follow only slowly, is detected as a change too),
/// joins the candidate ([`gather_candidate`] says when it restarts it instead; a candidate whose newest point
/// is older than [`CHANGE_LAPSE_WINDOWS`] persistence windows lapses), and a candidate that [`change_persisted`] replaces the
/// estimate (digging or dumping).
#[inline]
pub fn update_cell(cell: &mut Cell, obs: &Observation, p: &CellParams) -> Outcome {
    let (z, var_m) = (obs.z_m, obs.variance_m2);
    if !within_variance_bound(var_m, p.max_variance_m2) {
        return Outcome::RejectedVariance;
    }
    if cell.count == 0 {
        *cell = Cell {
            last_update_ns: obs.stamp_ns,
            height_m: z,
            variance_m2: var_m,
            min_m: z,
            max_m: z,
            intensity: obs.intensity,
            count: 1,
            last_source: obs.source,
            ..Cell::EMPTY
        };
        return Outcome::Fused;
    }
    cell.min_m = cell.min_m.min(z);
    cell.max_m = cell.max_m.max(z);
    if obs.stamp_ns < cell.last_update_ns {
        let age_s = elapsed_s(obs.stamp_ns, cell.last_update_ns);
        let var_s = stale_measurement_variance(var_m, p.forget_rate_m2_per_s, age_s);
        if !within_gate(z, cell.height_m, cell.variance_m2, var_s, p.gate_sigma_sq) {
            return Outcome::StaleGated;
        }
        (cell.height_m, cell.variance_m2) = fuse_height(cell.height_m, cell.variance_m2, z, var_s);
        cell.count = cell.count.saturating_add(1);
        cell.intensity = running_mean(cell.intensity, cell.count, obs.intensity);
        return Outcome::FusedStale;
    }
    let dt_s = elapsed_s(cell.last_update_ns, obs.stamp_ns);
    let var_prior = forget_variance(cell.variance_m2, p.forget_rate_m2_per_s, dt_s);
    if cell.change_count > 0 && !candidate_live(cell, obs, p) {
        absorb_candidate(cell, p); // it lapsed without becoming a change
    }
    let nearer_candidate = cell.change_count > 0
        && obs.stamp_ns >= cell.change_first_ns
        && (z - cell.change_height_m).abs() < (z - cell.height_m).abs();
    if !nearer_candidate && within_gate(z, cell.height_m, var_prior, var_m, p.gate_sigma_sq) {
        (cell.height_m, cell.variance_m2) = fuse_height(cell.height_m, var_prior, z, var_m);
        cell.count = cell.count.saturating_add(1);
        cell.intensity = running_mean(cell.intensity, cell.count, obs.intensity);
        cell.last_update_ns = obs.stamp_ns;
        cell.last_source = obs.source;
        if cell.change_count > 0 && obs.stamp_ns >= cell.change_first_ns {
            vote_against_candidate(cell, p);
        }
        return Outcome::Fused;
    }
    gather_candidate(cell, obs, p);
    if !change_persisted(
        cell.change_count,
        cell.change_agree,
        cell.change_newest_ns - cell.change_first_ns,
        p.change_min_points,
        p.change_persist_ns,
    ) {
        return Outcome::Gated;
    }
    cell.height_m = cell.change_height_m;
    cell.variance_m2 = cell.change_variance_m2;
    cell.intensity = obs.intensity;
    cell.count = u32::from(cell.change_count);
    cell.last_update_ns = cell.change_newest_ns;
    cell.last_source = obs.source;
    cell.change_count = 0;
    cell.change_agree = 0;
    cell.change_other = 0;
    Outcome::Changed
}

/// How many times the candidate's points the third-surface points since it began must number before the
/// candidate starts over from one of them.
pub const THIRD_SURFACE_RATIO: u16 = 3;

/// Third-surface points outnumber the candidate's [`THIRD_SURFACE_RATIO`] times over.
fn third_surface_dominates(other: u16, candidate: u16) -> bool {
    u32::from(other) > u32::from(THIRD_SURFACE_RATIO) * u32::from(candidate)
}

/// Counts a point that does not support the pending candidate; the candidate ends once
/// [`agreement_outvotes`].
fn vote_against_candidate(cell: &mut Cell, p: &CellParams) {
    cell.change_agree = cell.change_agree.saturating_add(1);
    if agreement_outvotes(cell.change_agree, cell.change_count) {
        absorb_candidate(cell, p);
    }
}

/// Ends a candidate that did not become a change (outvoted or lapsed). Its points — an outlier burst, or the
/// tail of the noise nearer the candidate than the estimate — are fused into the estimate as one measurement
/// when that passes the gate, so diverting them leaves the estimate unbiased; otherwise they are dropped.
fn absorb_candidate(cell: &mut Cell, p: &CellParams) {
    let (z, var) = (cell.change_height_m, cell.change_variance_m2);
    if within_gate(z, cell.height_m, cell.variance_m2, var, p.gate_sigma_sq) {
        (cell.height_m, cell.variance_m2) = fuse_height(cell.height_m, cell.variance_m2, z, var);
        cell.count = cell.count.saturating_add(u32::from(cell.change_count));
    }
    cell.change_count = 0;
    cell.change_agree = 0;
    cell.change_other = 0;
}

/// How many persistence windows a candidate waits for its next point before it lapses. Longer than one
/// window so a sparsely hit cell (a point every few frames, as on a pit floor seen past its wall) still
/// gathers a change; a spurious candidate is ended by the agreeing points' votes, not by this timeout.
pub const CHANGE_LAPSE_WINDOWS: i64 = 4;

/// A candidate is pending and its newest point is within [`CHANGE_LAPSE_WINDOWS`] persistence windows.
fn candidate_live(cell: &Cell, obs: &Observation, p: &CellParams) -> bool {
    cell.change_count > 0
        && obs.stamp_ns.abs_diff(cell.change_newest_ns)
            <= (p.change_persist_ns * CHANGE_LAPSE_WINDOWS).unsigned_abs()
}

/// Adds a point that disagrees with the estimate (or is nearer the candidate) to the candidate surface with
/// eqs 4–5, or starts a new candidate from it.
///
/// A point that disagrees with a pending candidate as well is a third surface. Below the candidate it is a ray that went through it, so the candidate is not solid ground there
/// (bucket residue held over a cut): it votes against it, and once outvoted the candidate starts over.
/// Above it — the bucket passing over, the returns of a step face spread by range noise into the cell beside
/// it, which can be most of such a cell's returns — it neither restarts the candidate nor votes; only when
/// such points outnumber the candidate's own [`THIRD_SURFACE_RATIO`] times over does it start over.
fn gather_candidate(cell: &mut Cell, obs: &Observation, p: &CellParams) {
    let agrees = cell.change_count > 0
        && within_gate(
            obs.z_m,
            cell.change_height_m,
            cell.change_variance_m2,
            obs.variance_m2,
            p.gate_sigma_sq,
        );
    if agrees {
        (cell.change_height_m, cell.change_variance_m2) = fuse_height(
            cell.change_height_m,
            cell.change_variance_m2,
            obs.z_m,
            obs.variance_m2,
        );
        cell.change_count = cell.change_count.saturating_add(1);
        cell.change_first_ns = cell.change_first_ns.min(obs.stamp_ns);
        cell.change_newest_ns = cell.change_newest_ns.max(obs.stamp_ns);
        return;
    }
    if cell.change_count > 0 {
        if obs.z_m < cell.change_height_m {
            // Seen through: the candidate can not be solid ground there.
            vote_against_candidate(cell, p);
            if cell.change_count > 0 {
                return;
            }
        } else {
            cell.change_other = cell.change_other.saturating_add(1);
            if !third_surface_dominates(cell.change_other, cell.change_count) {
                return;
            }
        }
    }
    if cell.change_count > 0 {
        absorb_candidate(cell, p);
    }
    cell.change_height_m = obs.z_m;
    cell.change_variance_m2 = obs.variance_m2;
    cell.change_count = 1;
    cell.change_agree = 0;
    cell.change_other = 0;
    cell.change_first_ns = obs.stamp_ns;
    cell.change_newest_ns = obs.stamp_ns;
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;
    const VAR: f32 = 0.0004; // σ_m = 2 cm

    fn params() -> CellParams {
        crate::elevation::FusionConfig::default().cell_params()
    }

    fn obs(z_m: f32, stamp_ns: i64, source: u16) -> Observation {
        Observation {
            z_m,
            variance_m2: VAR,
            intensity: f32::NAN,
            stamp_ns,
            source,
        }
    }

    /// A cell fused from `n` points at 1.0 m, 0.1 s apart, ending at `t_end`.
    fn settled(n: usize, t_end: i64) -> Cell {
        let mut cell = Cell::EMPTY;
        for k in 0..n {
            let t = t_end - (n - 1 - k) as i64 * S / 10;
            let z = 1.0 + if k % 2 == 0 { 0.01 } else { -0.01 };
            assert_eq!(
                update_cell(&mut cell, &obs(z, t, 0), &params()),
                Outcome::Fused
            );
        }
        cell
    }

    #[test]
    fn the_cell_is_one_cache_line() {
        assert_eq!(std::mem::size_of::<Cell>(), 64);
    }

    #[test]
    fn first_point_initialises_every_layer() {
        let mut cell = Cell::EMPTY;
        let o = Observation {
            intensity: 7.0,
            ..obs(0.5, 3 * S, 2)
        };
        assert_eq!(update_cell(&mut cell, &o, &params()), Outcome::Fused);
        let layers = (
            cell.height_m,
            cell.variance_m2,
            cell.min_m,
            cell.max_m,
            cell.intensity,
        );
        assert_eq!(layers, (0.5, VAR, 0.5, 0.5, 7.0));
        assert_eq!(
            (cell.count, cell.last_update_ns, cell.last_source),
            (1, 3 * S, 2)
        );
    }

    #[test]
    fn forgetting_inflates_the_prior_by_rate_times_gap_before_eqs_4_and_5() {
        let mut cell = settled(20, 10 * S);
        let (h0, v0) = (cell.height_m, cell.variance_m2);
        // 100 s later a point 5 cm higher: prior variance v0 + 1e-5 · 100.
        assert_eq!(
            update_cell(&mut cell, &obs(h0 + 0.05, 110 * S, 0), &params()),
            Outcome::Fused
        );
        let prior = v0 + 1e-3;
        let k = prior / (prior + VAR);
        assert!(
            (cell.height_m - (h0 + k * 0.05)).abs() < 1e-6,
            "{}",
            cell.height_m
        );
        assert!((cell.variance_m2 - prior * VAR / (prior + VAR)).abs() < 1e-9);
        // The fresh point dominates (k ≈ 0.7), where without forgetting it would weigh v0/(v0+σ_m²) ≈ 0.06.
        assert!(k > 0.7 && v0 / (v0 + VAR) < 0.07, "k {k}, v0 {v0}");
        assert_eq!(cell.last_update_ns, 110 * S);
    }

    #[test]
    fn a_point_above_the_variance_bound_leaves_the_cell_untouched() {
        let mut cell = settled(5, S);
        let before = cell;
        let o = Observation {
            variance_m2: 0.011,
            ..obs(3.0, 2 * S, 1)
        };
        assert_eq!(
            update_cell(&mut cell, &o, &params()),
            Outcome::RejectedVariance
        );
        assert_eq!(
            format!("{cell:?}"),
            format!("{before:?}"),
            "NaN layers compare as text"
        );
    }

    #[test]
    fn a_single_outlier_does_not_move_the_cell_and_two_agreeing_points_outvote_it() {
        let mut cell = settled(30, 3 * S);
        let h = cell.height_m;
        assert_eq!(
            update_cell(&mut cell, &obs(1.5, 3 * S + S / 10, 0), &params()),
            Outcome::Gated
        );
        assert_eq!(
            (cell.height_m, cell.count, cell.last_update_ns),
            (h, 30, 3 * S)
        );
        assert_eq!((cell.change_count, cell.max_m), (1, 1.5));
        assert_eq!(
            update_cell(&mut cell, &obs(1.0, 3 * S + S / 5, 0), &params()),
            Outcome::Fused
        );
        assert_eq!((cell.change_count, cell.change_agree), (1, 1), "a tie");
        assert_eq!(
            update_cell(&mut cell, &obs(1.0, 3 * S + 3 * S / 10, 0), &params()),
            Outcome::Fused
        );
        assert_eq!(cell.change_count, 0, "agreement outvotes the disagreement");
    }

    #[test]
    fn a_cut_seen_through_mixed_returns_is_accepted_once_it_outvotes_the_old_surface() {
        let mut cell = settled(30, 3 * S);
        // From t = 3.1 s two of every three points see the cut 35 cm down; the third hits the old surface
        // (a pit edge). The old rule cleared the candidate at every agreeing point and never changed.
        let mut outcome = Outcome::Gated;
        let mut k = 1;
        while outcome != Outcome::Changed && k < 30 {
            let z = if k % 3 == 0 { 1.0 } else { 0.65 };
            outcome = update_cell(&mut cell, &obs(z, 3 * S + k * S / 20, 1), &params());
            k += 1;
        }
        assert_eq!(outcome, Outcome::Changed, "after {k} points");
        assert!(k <= 12, "within the window plus a point: {k}");
        assert!((cell.height_m - 0.65).abs() < 0.01, "{}", cell.height_m);
    }

    #[test]
    fn a_third_surface_does_not_restart_an_established_candidate() {
        let mut cell = settled(30, 3 * S);
        for k in 1..=4 {
            update_cell(&mut cell, &obs(0.65, 3 * S + k * S / 10, 1), &params());
        }
        // A bucket edge 30 cm above the cut, between the candidate's points.
        assert_eq!(
            update_cell(&mut cell, &obs(0.95 + 0.3, 3 * S + S / 2, 1), &params()),
            Outcome::Gated
        );
        assert_eq!(cell.change_count, 4, "left out, not restarted");
        assert_eq!(
            update_cell(&mut cell, &obs(0.65, 3 * S + 6 * S / 10, 1), &params()),
            Outcome::Changed
        );
    }

    #[test]
    fn a_persistent_disagreement_becomes_the_surface_after_the_window() {
        let mut cell = settled(30, 3 * S);
        // Points 30 cm lower every 0.1 s from t = 3.1 s: gated until they span 0.5 s (t = 3.6 s).
        for k in 1..=5 {
            let o = obs(0.7, 3 * S + k * S / 10, 1);
            assert_eq!(
                update_cell(&mut cell, &o, &params()),
                Outcome::Gated,
                "t = 3.{k} s"
            );
        }
        let o = obs(0.7, 3 * S + 6 * S / 10, 1);
        assert_eq!(update_cell(&mut cell, &o, &params()), Outcome::Changed);
        assert!((cell.height_m - 0.7).abs() < 1e-6);
        assert!(
            (cell.variance_m2 - VAR / 6.0).abs() < 1e-9,
            "{}",
            cell.variance_m2
        );
        assert_eq!(
            (cell.count, cell.last_update_ns, cell.last_source),
            (6, 3 * S + 6 * S / 10, 1)
        );
        assert!(
            (cell.max_m - 1.01).abs() < 1e-6,
            "the old surface stays in the max layer"
        );
    }

    #[test]
    fn a_disagreement_with_a_gap_longer_than_the_lapse_starts_over() {
        let mut cell = settled(30, 3 * S);
        // The lapse is four 0.5 s windows: a 2.1 s gap ends the first candidate.
        for t in [
            3 * S + S / 10,
            3 * S + S / 5,
            5 * S + 3 * S / 10,
            5 * S + 4 * S / 10,
        ] {
            assert_eq!(
                update_cell(&mut cell, &obs(0.7, t, 1), &params()),
                Outcome::Gated
            );
        }
        assert_eq!(cell.change_count, 2, "restarted at t = 5.3 s");
    }

    #[test]
    fn a_late_point_fuses_with_its_age_inflated_variance_and_never_moves_time_or_source() {
        let mut cell = settled(10, 10 * S);
        let (h0, v0) = (cell.height_m, cell.variance_m2);
        // Captured 50 s before the last update, 2 cm high: variance σ_m² + 1e-5 · 50.
        let o = obs(h0 + 0.02, -40 * S, 3);
        assert_eq!(update_cell(&mut cell, &o, &params()), Outcome::FusedStale);
        let var_s = VAR + 5e-4;
        assert!((cell.height_m - (h0 + v0 / (v0 + var_s) * 0.02)).abs() < 1e-6);
        assert_eq!(
            (cell.last_update_ns, cell.last_source, cell.count),
            (10 * S, 0, 11)
        );
    }

    #[test]
    fn a_late_point_outside_the_gate_is_dropped_and_never_starts_a_change() {
        let mut cell = settled(10, 10 * S);
        for k in 0..10 {
            let o = obs(1.3, 9 * S - k * S / 10, 1);
            assert_eq!(update_cell(&mut cell, &o, &params()), Outcome::StaleGated);
        }
        assert_eq!(cell.change_count, 0);
        assert!((cell.height_m - 1.0).abs() < 0.01);
    }
}
