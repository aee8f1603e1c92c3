use super::*;

/// Standard normals by Box–Muller on SplitMix64.
pub(crate) fn normal(rng: &mut SplitMix64) -> f64 {
    let u = |rng: &mut SplitMix64| ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let (a, b) = (u(rng), u(rng));
    (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
}

/// What a LiDAR at `sensor` sees of a sphere: rays on a grid of `step_rad` that hit it, each range
/// perturbed by `range_sigma_m` along its ray; plus a pole below the sphere.
pub(crate) fn scan_sphere(
    sensor: Point3<f64>,
    center: Point3<f64>,
    radius: f64,
    step_rad: f64,
    range_sigma_m: f64,
    rng: &mut SplitMix64,
) -> Vec<Point3<f64>> {
    let to = center - sensor;
    let (az0, el0) = (to.y.atan2(to.x), (to.z / to.norm()).asin());
    let half = (radius / to.norm()).asin() * 1.3 + 0.06;
    let n = (2.0 * half / step_rad) as i32;
    let mut out = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let az = az0 - half + f64::from(i) * step_rad;
            let el = el0 - half + f64::from(j) * step_rad;
            let dir = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            // Ray–sphere, then ray–pole (a vertical cylinder of 2.5 cm under the sphere).
            let oc = sensor - center;
            let b = oc.dot(&dir);
            let disc = b * b - (oc.norm_squared() - radius * radius);
            let range = if disc >= 0.0 {
                Some(-b - disc.sqrt())
            } else {
                let (dx, dy) = (dir.x, dir.y);
                let (ox, oy) = (sensor.x - center.x, sensor.y - center.y);
                let (a2, b2, c2) = (
                    dx * dx + dy * dy,
                    ox * dx + oy * dy,
                    ox * ox + oy * oy - 0.025f64.powi(2),
                );
                let d2 = b2 * b2 - a2 * c2;
                (d2 >= 0.0)
                    .then(|| (-b2 - d2.sqrt()) / a2)
                    .filter(|&t| (sensor + dir * t).z < center.z - radius)
            };
            if let Some(t) = range {
                out.push(sensor + dir * (t + range_sigma_m * normal(rng)));
            }
        }
    }
    out
}

#[test]
fn sphere_through_four_points_solves_eq_1() {
    let c = Point3::new(100.0, -40.0, 3.0);
    let r = 0.25;
    let p = [
        c + Vector3::new(r, 0.0, 0.0),
        c + Vector3::new(0.0, r, 0.0),
        c + Vector3::new(0.0, 0.0, -r),
        c + Vector3::new(-r, 0.0, 0.0).normalize() * r,
    ];
    let (s, radius) = sphere_through(&p).expect("a sphere");
    assert!((s - c).norm() < 1e-9 && (radius - r).abs() < 1e-9);
    let flat = [p[0], p[1], p[3], Point3::new(c.x, c.y - r, c.z)];
    assert!(
        sphere_through(&flat).is_none(),
        "four coplanar points fix no sphere"
    );
}

/// A 0.25 m target 15 m from the sensor at 1 cm range noise, with its pole and 30 % clutter: the
/// centre comes out within 5 mm with the radius known (the site-error goal rests on this), and
/// the fit repeats for its seed.
#[test]
fn fit_finds_a_noisy_cap_among_clutter_within_5_mm() {
    let mut rng = SplitMix64::new(42);
    let sensor = Point3::new(15.0, -7.0, 6.0);
    let mut worst_known: f64 = 0.0;
    let mut worst_free: f64 = 0.0;
    for k in 0..10 {
        let center = Point3::new(5.0 + f64::from(k), -6.0, 1.6);
        let mut points = scan_sphere(sensor, center, 0.25, 0.002, 0.01, &mut rng);
        let on_target = points.len();
        for _ in 0..on_target * 3 / 10 {
            let v = Vector3::new(normal(&mut rng), normal(&mut rng), normal(&mut rng)) * 0.2;
            points.push(center + v);
        }
        let cropped = crop_ball(&points, &center, 0.25 + 0.15);
        let config = SphereFitConfig::default();
        let known = fit_sphere(&cropped, Some(0.25), &config).expect("known radius");
        let free = fit_sphere(&cropped, None, &config).expect("free radius");
        assert_eq!(
            known,
            fit_sphere(&cropped, Some(0.25), &config).expect("again")
        );
        assert!(
            known.inliers * 10 >= on_target * 7,
            "{} inliers of {on_target}",
            known.inliers
        );
        assert!(
            (known.radius_m - 0.25).abs() < 0.02,
            "free radius {}",
            known.radius_m
        );
        assert!(
            known.residual_rms_m < 0.012,
            "residual {}",
            known.residual_rms_m
        );
        worst_known = worst_known.max((known.center_m - center).norm());
        worst_free = worst_free.max((free.center_m - center).norm());
    }
    eprintln!("worst centre error: {worst_known:.4} m radius known, {worst_free:.4} m free");
    assert!(
        worst_known < 0.005,
        "centre error {worst_known} m with the radius known"
    );
    assert!(
        worst_free < 0.03,
        "centre error {worst_free} m with the radius free"
    );
}

#[test]
fn too_few_points_and_no_consensus_are_typed_errors() {
    let config = SphereFitConfig::default();
    let few = vec![Point3::new(0.0, 0.0, 0.0); 5];
    assert!(matches!(
        fit_sphere(&few, None, &config),
        Err(SphereFitError::TooFewPoints {
            points: 5,
            needed: 20
        })
    ));
    // A plane is no sphere of radius 0.25.
    let plane: Vec<Point3<f64>> = (0..400)
        .map(|i| Point3::new(f64::from(i % 20) * 0.05, f64::from(i / 20) * 0.05, 0.0))
        .collect();
    assert!(matches!(
        fit_sphere(&plane, Some(0.25), &config),
        Err(SphereFitError::NoConsensus { .. })
    ));
    // NaNs are dropped before counting.
    let mut nan = plane.clone();
    nan.iter_mut().for_each(|p| p.x = f64::NAN);
    assert!(matches!(
        fit_sphere(&nan, None, &config),
        Err(SphereFitError::TooFewPoints { points: 0, .. })
    ));
}
