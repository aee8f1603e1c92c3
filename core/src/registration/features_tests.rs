use super::*;
use crate::registration::rng::SplitMix64;
use crate::Iso3;
use nalgebra::{Translation3, UnitQuaternion};

/// A uniform value in `[-a, a]`.
fn jitter(rng: &mut SplitMix64, a: f64) -> f64 {
    (rng.next_u64() as f64 / u64::MAX as f64 * 2.0 - 1.0) * a
}

/// A smooth bumpy surface on a 2 m × 2 m square, 4 cm spacing, with `noise_m` of uniform noise in z;
/// a polynomial term breaks the symmetries of the sine product, so neighbourhoods differ.
fn bumps(noise_m: f64, seed: u64) -> Vec<Point3<f64>> {
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    for i in 0..50 {
        for j in 0..50 {
            let (x, y) = (i as f64 * 0.04, j as f64 * 0.04);
            let z = 0.25 * (2.1 * x + 0.4).sin() * (2.9 * y).cos() + 0.15 * x * x * y - 0.1 * y * y
                + jitter(&mut rng, noise_m);
            out.push(Point3::new(x, y, z));
        }
    }
    out
}

fn pose() -> Iso3 {
    Iso3::from_parts(
        Translation3::new(12.0, -30.0, 1.5),
        UnitQuaternion::from_euler_angles(0.2, -0.1, 2.4),
    )
}

#[test]
fn normals_of_a_noisy_plane_are_within_3_degrees_and_face_the_viewpoint() {
    // A tilted 2 m square, 5 cm spacing, 1 cm uniform noise along the normal.
    let truth = Vector3::new(0.3, -0.2, 1.0).normalize();
    let (a, b) = (truth.cross(&Vector3::x()).normalize(), Vector3::zeros());
    let c = truth.cross(&a);
    let mut rng = SplitMix64::new(3);
    let points: Vec<Point3<f64>> = (0..1600)
        .map(|k| {
            let (i, j) = ((k % 40) as f64 * 0.05, (k / 40) as f64 * 0.05);
            Point3::from(b + a * i + c * j + truth * jitter(&mut rng, 0.01))
        })
        .collect();
    let below = Point3::from(-truth * 10.0);
    for orientation in [
        NormalOrientation::TowardViewpoint(Point3::from(truth * 10.0)),
        NormalOrientation::AwayFrom(below),
    ] {
        let normals = estimate_normals(&points, 0.2, 64, orientation);
        let worst_deg = normals
            .iter()
            .map(|n| {
                n.map_or(180.0, |n| {
                    n.dot(&truth).clamp(-1.0, 1.0).acos().to_degrees()
                })
            })
            .fold(0.0, f64::max);
        assert!(worst_deg < 3.0, "worst normal error {worst_deg:.2}°");
    }
    // A line fixes no plane; an empty input gives nothing.
    let line: Vec<Point3<f64>> = (0..10)
        .map(|i| Point3::new(i as f64 * 0.01, 0.0, 0.0))
        .collect();
    assert_eq!(normal_from_neighbours(&line), None);
    assert!(estimate_normals(&[], 0.2, 64, NormalOrientation::AwayFrom(below)).is_empty());
}

#[test]
fn pair_features_are_zero_on_a_plane_and_invariant_to_pose_and_order() {
    let up = Vector3::z();
    let f = pair_features(&Point3::origin(), &up, &Point3::new(1.0, 0.5, 0.0), &up);
    assert_eq!(
        f.map(|f| f.map(|x| (x.abs() < 1e-12) as u8)),
        Some([1, 1, 1])
    );
    let (p1, n1) = (
        Point3::new(0.1, 0.2, 0.3),
        Vector3::new(0.2, 0.1, 1.0).normalize(),
    );
    let (p2, n2) = (
        Point3::new(0.5, -0.1, 0.2),
        Vector3::new(-0.6, 0.3, 0.7).normalize(),
    );
    let f = pair_features(&p1, &n1, &p2, &n2).expect("a generic pair has a frame");
    let t = pose();
    let moved = pair_features(&(t * p1), &(t * n1), &(t * p2), &(t * n2)).expect("frame");
    let swapped = pair_features(&p2, &n2, &p1, &n1).expect("frame");
    for k in 0..3 {
        assert!((f[k] - moved[k]).abs() < 1e-12 && (f[k] - swapped[k]).abs() < 1e-12);
    }
    assert_eq!(pair_features(&p1, &n1, &p1, &n2), None);
}

#[test]
fn fpfh_is_invariant_to_a_rigid_motion_and_tells_bumps_from_a_plane() {
    let points = bumps(0.0, 1);
    let view = Point3::new(1.0, 1.0, 10.0);
    let normals_of = |p: &[Point3<f64>], v: Point3<f64>| -> Vec<Vector3<f64>> {
        estimate_normals(p, 0.12, 64, NormalOrientation::TowardViewpoint(v))
            .into_iter()
            .map(|n| n.expect("the surface fixes every normal"))
            .collect()
    };
    let f = fpfh(&points, &normals_of(&points, view), 0.25, 128);
    let t = pose();
    let moved: Vec<Point3<f64>> = points.iter().map(|p| t * p).collect();
    let g = fpfh(&moved, &normals_of(&moved, t * view), 0.25, 128);
    // A pair whose angle lies on a bin edge may change bin with round-off: one pair weighs
    // 100/k ≈ 0.8 of a block here, so the worst bin may move by that. Measured: no bin moves at all.
    let mut change: Vec<f32> = f
        .iter()
        .zip(&g)
        .map(|(a, b)| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max)
        })
        .collect();
    change.sort_by(f32::total_cmp);
    let (p99, worst) = (change[change.len() * 99 / 100], change[change.len() - 1]);
    assert!(
        p99 < 1e-3 && worst < 2.0,
        "bin change p99 {p99}, worst {worst}"
    );
    // Every block sums to 100; a plane's descriptor (all mass in the middle bins) is far from a bump's.
    assert!(f[1000]
        .chunks(FPFH_BINS)
        .all(|b| (b.iter().sum::<f32>() - 100.0).abs() < 1e-3));
    let flat: Vec<Point3<f64>> = points.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let h = fpfh(&flat, &vec![Vector3::z(); flat.len()], 0.25, 128);
    let distance = |a: &Fpfh, b: &Fpfh| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f32>();
    assert!(distance(&f[1000], &h[1000]).sqrt() > 20.0);
    assert!(distance(&h[1000], &h[1001]).sqrt() < 1e-3);
}

#[test]
fn mutual_matches_of_a_moved_noisy_copy_are_mostly_the_same_points() {
    // The same surface sampled again with 5 mm noise and moved: its matches should point back at the
    // same grid position or near it (neighbouring points have similar descriptors). Measured: 1 465 mutual
    // matches, 58 % within 4 cm (one grid step), 84 % within 8 cm; random pairs would give < 1 %.
    let (a, b) = (bumps(0.005, 1), bumps(0.005, 2));
    let t = pose();
    let b: Vec<Point3<f64>> = b.iter().map(|p| t * p).collect();
    let describe = |p: &[Point3<f64>], v: Point3<f64>| {
        let n: Vec<Vector3<f64>> =
            estimate_normals(p, 0.12, 64, NormalOrientation::TowardViewpoint(v))
                .into_iter()
                .map(|n| n.unwrap_or_else(Vector3::z))
                .collect();
        fpfh(p, &n, 0.25, 128)
    };
    let view = Point3::new(1.0, 1.0, 10.0);
    let matches = match_features(&describe(&a, view), &describe(&b, t * view), true);
    let near = matches
        .iter()
        .filter(|&&(i, j)| (a[i] - a[j]).norm() <= 0.08)
        .count();
    let share = near as f64 / matches.len().max(1) as f64;
    assert!(matches.len() > 500, "{} mutual matches", matches.len());
    assert!(
        share > 0.75,
        "{:.1} % of matches within 8 cm",
        share * 100.0
    );
    assert!(match_features(&[], &describe(&b, view), true).is_empty());
}
