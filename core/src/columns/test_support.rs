//! Synthetic scans of columns for the tests: points on the faces a scanner sees, with noise and clutter.

use super::{ColumnModel, Section};
use crate::registration::rng::SplitMix64;
use nalgebra::Point3;

/// A standard normal draw (Box–Muller).
pub fn gauss(rng: &mut SplitMix64) -> f64 {
    let u = |r: &mut SplitMix64| ((r.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let (a, b) = (u(rng), u(rng));
    (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
}

/// A 0.6 m square column at (x, y) on a base at z = 10, yawed by `yaw_rad`, 3.6 m when finished.
pub fn square(id: &str, x_m: f64, y_m: f64, yaw_rad: f64) -> ColumnModel {
    ColumnModel {
        id: id.into(),
        global_id: String::new(),
        base_site_m: [x_m, y_m, 10.0],
        yaw_rad,
        section: Section::Rect {
            width_m: 0.6,
            depth_m: 0.4,
        },
        design_height_m: 3.6,
    }
}

/// A round column of 0.5 m.
pub fn round(id: &str, x_m: f64, y_m: f64) -> ColumnModel {
    ColumnModel {
        section: Section::Round { diameter_m: 0.5 },
        ..square(id, x_m, y_m, 0.0)
    }
}

/// Points on `column` built to `height_m`: its sides every `spacing_m` (rows `row_m` apart), its top face
/// and a ground ring, each with `noise_m` (1σ) along the surface normal, in the site frame.
pub fn scan(
    column: &ColumnModel,
    height_m: f64,
    spacing_m: f64,
    row_m: f64,
    noise_m: f64,
    rng: &mut SplitMix64,
) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    let put = |p: Point3<f64>, out: &mut Vec<[f64; 3]>| {
        let s = column.site_from_column(&p);
        out.push([s.x, s.y, s.z]);
    };
    let [hx, hy] = column.section.half_extents_m();
    let rows = (height_m / row_m).floor() as usize;
    // Sides.
    for r in 0..=rows {
        let z = r as f64 * row_m;
        if z > height_m {
            break;
        }
        match column.section {
            Section::Rect { .. } => {
                let per = |half: f64| (2.0 * half / spacing_m).ceil() as usize;
                for (axis, half, other) in [(0, hx, hy), (1, hy, hx)] {
                    for side in [-1.0, 1.0] {
                        for k in 0..per(other) {
                            let u = -other + (k as f64 + 0.5) * spacing_m;
                            let d = side * (half + noise_m * gauss(rng));
                            let p = if axis == 0 {
                                Point3::new(d, u, z)
                            } else {
                                Point3::new(u, d, z)
                            };
                            put(p, &mut out);
                        }
                    }
                }
            }
            Section::Round { diameter_m } => {
                let r0 = 0.5 * diameter_m;
                let n = (std::f64::consts::TAU * r0 / spacing_m).ceil() as usize;
                for k in 0..n {
                    let a = k as f64 * std::f64::consts::TAU / n as f64;
                    let r = r0 + noise_m * gauss(rng);
                    put(Point3::new(r * a.cos(), r * a.sin(), z), &mut out);
                }
            }
        }
    }
    // Top face.
    if height_m > 0.0 {
        let n = (2.0 * hx.max(hy) / spacing_m).ceil() as i64;
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (i as f64 * 0.5 * spacing_m, j as f64 * 0.5 * spacing_m);
                let inside = match column.section {
                    Section::Rect { .. } => x.abs() < hx && y.abs() < hy,
                    Section::Round { diameter_m } => x.hypot(y) < 0.5 * diameter_m,
                };
                if inside {
                    put(Point3::new(x, y, height_m + noise_m * gauss(rng)), &mut out);
                }
            }
        }
    }
    // Ground ring.
    let reach = hx.max(hy);
    for i in -20..=20 {
        for j in -20..=20 {
            let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
            let r = x.hypot(y);
            if r > reach + 0.35 && r < reach + 1.8 {
                put(Point3::new(x, y, noise_m * gauss(rng)), &mut out);
            }
        }
    }
    out
}
