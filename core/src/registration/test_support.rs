//! Test fixtures for registration: the real small_gicp pair, exact-truth pairs made from it, a synthetic
//! terrain, and the rotation/translation difference of two transforms.
//!
//! `core` does no I/O; only its tests read `tests/data/real/` (at the repository root), with a minimal reader of the binary
//! little-endian PLY those files are (the `formats` crate sits above `core`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::rng::SplitMix64;
use crate::{Iso3, PointCloud};
use nalgebra::{Matrix4, Point3, Vector3};
use std::path::{Path, PathBuf};

/// `tests/data/real/<file>` of the repository; panics naming the file and the folder when it is missing.
pub fn real(file: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/real")
        .join(file);
    assert!(
        path.exists(),
        "real test file {} is missing: it ships in tests/data/real (see its README)",
        path.display()
    );
    path
}

/// The xyz of a binary little-endian PLY whose vertex properties are all `float`.
pub fn read_ply_xyz(path: &Path) -> PointCloud {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let marker = b"end_header\n";
    let end = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .unwrap()
        + marker.len();
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.contains("binary_little_endian"));
    let count: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let props = header
        .lines()
        .filter(|l| l.starts_with("property float"))
        .count();
    let f = |i: usize| f32::from_le_bytes(bytes[end + 4 * i..end + 4 * i + 4].try_into().unwrap());
    let xyz = (0..count)
        .map(|i| [f(i * props), f(i * props + 1), f(i * props + 2)])
        .collect();
    PointCloud::from_xyz(xyz)
}

/// The 4 × 4 row-major transform in a text file of 16 numbers.
pub fn read_transform(path: &Path) -> Iso3 {
    let text = std::fs::read_to_string(path).unwrap();
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    let m = Matrix4::from_row_slice(&v[..16]);
    let rotation = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Iso3::from_parts(
        nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rotation.into(),
    )
}

/// Rotation (degrees) and translation (m) of `a⁻¹ b`.
pub fn difference_deg_m(a: &Iso3, b: &Iso3) -> (f64, f64) {
    let d = a.inverse() * b;
    (d.rotation.angle().to_degrees(), d.translation.vector.norm())
}

/// A standard normal sample (Box–Muller).
pub fn gaussian(rng: &mut SplitMix64) -> f64 {
    let u = |rng: &mut SplitMix64| ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let (u1, u2) = (u(rng), u(rng));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A uniform sample in `[lo, hi)`.
pub fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// `cloud` moved by `target_from_source`, with isotropic noise of `sigma_m` per axis, keeping only
/// the points (in the source frame) that `keep` accepts.
pub fn moved_noisy(
    cloud: &PointCloud,
    target_from_source: &Iso3,
    sigma_m: f64,
    seed: u64,
    keep: impl Fn(&[f32; 3]) -> bool,
) -> PointCloud {
    let mut rng = SplitMix64::new(seed);
    let xyz = cloud
        .xyz
        .iter()
        .filter(|p| keep(p))
        .map(|p| {
            let q = target_from_source * Point3::from(p.map(f64::from));
            let n = Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng));
            let q = q + sigma_m * n;
            [q.x as f32, q.y as f32, q.z as f32]
        })
        .collect();
    PointCloud::from_xyz(xyz)
}

/// Ground of a 40 m × 40 m site: a gentle slope (3 % and 2 %) with 5 cm undulation and 1 cm roughness.
fn ground_z(x: f64, y: f64) -> f64 {
    0.03 * x + 0.02 * y + 0.05 * (0.7 * x).sin() * (0.5 * y).cos()
}

/// One independent sampling of the terrain scene (ground plus three boxes, in the site frame):
/// `ground_points` on the ground and about a tenth as many on the boxes' sides and tops.
pub fn terrain_scene(ground_points: usize, with_boxes: bool, seed: u64) -> PointCloud {
    let mut rng = SplitMix64::new(seed);
    let mut xyz = Vec::with_capacity(ground_points * 11 / 10);
    for _ in 0..ground_points {
        let (x, y) = (
            uniform(&mut rng, -20.0, 20.0),
            uniform(&mut rng, -20.0, 20.0),
        );
        let z = ground_z(x, y) + 0.01 * gaussian(&mut rng);
        xyz.push([x as f32, y as f32, z as f32]);
    }
    // Boxes: centre x, centre y, half sizes (x, y), height.
    let boxes = [
        (6.0, 4.0, 1.0, 0.5, 1.5),
        (-8.0, 7.0, 0.6, 1.2, 2.0),
        (2.0, -9.0, 1.5, 1.5, 1.0),
    ];
    for (cx, cy, hx, hy, h) in boxes.iter().filter(|_| with_boxes) {
        let base = ground_z(*cx, *cy) - 0.1;
        for _ in 0..ground_points / 30 {
            let face = rng.below(5);
            let (s, t) = (uniform(&mut rng, -1.0, 1.0), uniform(&mut rng, 0.0, 1.0));
            let (x, y, z) = match face {
                0 => (cx + hx, cy + s * hy, base + t * h),
                1 => (cx - hx, cy + s * hy, base + t * h),
                2 => (cx + s * hx, cy + hy, base + t * h),
                3 => (cx + s * hx, cy - hy, base + t * h),
                _ => (cx + s * hx, cy + (2.0 * t - 1.0) * hy, base + h),
            };
            let noise = 0.005 * gaussian(&mut rng);
            xyz.push([(x + noise) as f32, (y + noise) as f32, z as f32]);
        }
    }
    PointCloud::from_xyz(xyz)
}
