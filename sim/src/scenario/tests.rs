//! Scenario tests against the simulator's own ground truth.

use super::*;
use crate::gnss::GnssModel;
use crate::scene::SphereConfig;
use crate::terrain::TerrainConfig;

fn small() -> ScenarioConfig {
    ScenarioConfig {
        duration_s: 0.5,
        points_per_frame: 2_000,
        ..Default::default()
    }
}

#[test]
fn same_seed_gives_identical_frames() {
    let a: Vec<_> = Scenario::new(small()).map(|f| f.cloud).collect();
    let b: Vec<_> = Scenario::new(small()).map(|f| f.cloud).collect();
    assert_eq!(a.len(), 5);
    assert_eq!(a, b);
}

#[test]
fn sphere_returns_lie_on_the_true_sphere_and_are_bright() {
    let config = ScenarioConfig {
        spheres: vec![SphereConfig {
            id: "S1".into(),
            x_m: 10.0,
            y_m: 8.0,
            height_m: 1.5,
            radius_m: 0.3,
        }],
        points_per_frame: 24_000,
        ..small()
    };
    assert_eq!(config.validate(), Ok(()));
    let mut sim = Scenario::new(config);
    let truth = sim.scene().spheres[0].clone();
    let frame = sim.next_frame().expect("first frame");
    let site = sitetwin_core::transform_cloud(
        &(frame.site_from_machine * frame.machine_from_sensor),
        &frame.cloud,
    );
    let intensity = frame.cloud.intensity.as_ref().expect("intensity");
    let on_sphere: Vec<(f64, f32)> = site
        .xyz
        .iter()
        .zip(intensity)
        .map(|(p, &i)| {
            (
                (nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
                    - truth.center_m)
                    .norm(),
                i,
            )
        })
        .filter(|(d, _)| *d < truth.radius_m + 0.1)
        .collect();
    assert!(
        on_sphere.len() >= 5,
        "the sphere is in view: {} returns",
        on_sphere.len()
    );
    for (d, i) in &on_sphere {
        assert!(
            (d - truth.radius_m).abs() < 0.08,
            "return {d} m from the centre"
        );
        assert!(*i > 100.0, "painted target intensity {i}");
    }
    let surveyed = sim.surveyed_spheres();
    assert_eq!(surveyed, sim.surveyed_spheres(), "survey is deterministic");
    assert!((surveyed[0].1 - truth.center_m).norm() < 0.01);
}

#[test]
fn gnss_fixes_follow_their_rate_and_the_true_antenna() {
    let half_rate = ScenarioConfig {
        gnss: GnssModel {
            rate_hz: 5.0,
            outlier_probability: 0.0,
            ..GnssModel::default()
        },
        ..small()
    };
    let frames: Vec<SimFrame> = Scenario::new(half_rate.clone()).collect();
    let with_fix = frames.iter().filter(|f| f.gnss.is_some()).count();
    assert_eq!(
        (frames.len(), with_fix),
        (5, 3),
        "fixes at 0, 0.2 and 0.4 s"
    );
    for f in frames.iter().filter(|f| f.gnss.is_some()) {
        let fix = f.gnss.expect("checked");
        let antenna =
            f.site_from_machine * nalgebra::Point3::from(Scenario::MACHINE_FROM_ANTENNA_M);
        let measured =
            sitetwin_core::geodesy::site_from_geodetic(&half_rate.site_origin, &fix.position);
        let e = measured - antenna.coords;
        assert!(e.xy().norm() < 0.1 && e.z.abs() < 0.15, "fix error {e:?}");
        assert_eq!(fix.stamp_ns, f.stamp_ns);
    }
}

#[test]
fn imu_samples_cover_every_period_once_and_see_the_yaw_rate() {
    let config = ScenarioConfig {
        duration_s: 1.0,
        points_per_frame: 100,
        ..ScenarioConfig::default()
    };
    let sim = Scenario::new(config.clone());
    let bias = sim.imu_bias();
    let frames: Vec<SimFrame> = sim.collect();
    let samples: Vec<&ImuSample> = frames.iter().flat_map(|f| &f.imu).collect();
    // 0.0 … 0.9 s at 200 Hz: samples 0..=180.
    assert_eq!(samples.len(), 181);
    assert!(samples
        .windows(2)
        .all(|w| w[1].stamp_ns - w[0].stamp_ns == 5_000_000));
    assert!(
        samples
            .windows(2)
            .all(|w| w[0].gyro_rad_s != w[1].gyro_rad_s),
        "fresh noise per sample"
    );
    let yaw_rate = config.speed_m_s / config.loop_radius_m;
    let mean_z: f64 = samples.iter().map(|s| s.gyro_rad_s[2]).sum::<f64>() / samples.len() as f64;
    // σ 0.002 / √181 ≈ 1.5e-4, plus the slope's small pitch and roll rates.
    assert!(
        (mean_z - bias.gyro_rad_s.z - yaw_rate).abs() < 2e-3,
        "yaw rate {mean_z} vs {yaw_rate}"
    );
    let mean_az: f64 = samples.iter().map(|s| s.accel_m_s2[2]).sum::<f64>() / samples.len() as f64;
    assert!((mean_az - 9.8).abs() < 0.3, "gravity on z: {mean_az}");
}

#[test]
fn the_nominal_extrinsic_is_off_by_exactly_the_configured_error() {
    let config = ScenarioConfig {
        extrinsic_error_m: 0.03,
        extrinsic_error_deg: 0.5,
        ..small()
    };
    let frame = Scenario::new(config).next_frame().expect("a frame");
    let error = frame.machine_from_sensor.inverse() * frame.machine_from_sensor_nominal;
    assert!((error.translation.vector.norm() - 0.03).abs() < 1e-12);
    assert!((error.rotation.angle().to_degrees() - 0.5).abs() < 1e-9);
    let exact = Scenario::new(small()).next_frame().expect("a frame");
    assert_eq!(
        exact.machine_from_sensor_nominal, exact.machine_from_sensor,
        "no error by default"
    );
    let spread: f64 = (0..4)
        .map(|k| (exact.joints_measured_rad[k] - exact.joints_rad[k]).abs())
        .fold(0.0, f64::max);
    assert!(spread > 0.0 && spread < 0.006, "joint noise {spread}");
}

#[test]
fn graded_truth_follows_earthwork_on_the_true_terrain() {
    use sitetwin_core::grading::{graded_area_m2, DesignPlane};
    let flat = TerrainConfig {
        waves: 0,
        extent_m: 40.0,
        resolution_m: 0.05,
        ..TerrainConfig::default()
    };
    let mut sim = Scenario::new(ScenarioConfig {
        terrain: flat,
        ..small()
    });
    let design = DesignPlane::level("pad", [11.0, 0.0], [2.0, 4.0], -0.5);
    assert_eq!(
        graded_area_m2(&sim.graded_truth(&design, 0.1, 0.1), 0.1),
        0.0
    );
    // Dig a 0.8 m-radius disc to design level in the middle of the pad.
    let removed = sim.terrain_mut().cut(11.0, 0.0, 0.8, -0.5);
    assert!(
        (removed - std::f64::consts::PI * 0.64 * 0.5).abs() < 0.05,
        "removed {removed} m³"
    );
    let area = graded_area_m2(&sim.graded_truth(&design, 0.1, 0.1), 0.1);
    // Cells whose ROI mean is within 10 cm of 50 cm down: at least 80 % of the ROI cut, so centres at least
    // 3 cm inside the disc's edge (bilinear edges soften it by under a grid cell).
    let disc = std::f64::consts::PI * 0.77 * 0.77;
    assert!(
        (area - disc).abs() < 0.25,
        "graded {area} m² vs disc {disc} m²"
    );
}

#[test]
fn out_of_range_settings_are_rejected() {
    let config = ScenarioConfig {
        spheres: vec![SphereConfig {
            id: "big".into(),
            x_m: 0.0,
            y_m: 0.0,
            height_m: 1.0,
            radius_m: 0.8,
        }],
        ..ScenarioConfig::default()
    };
    assert!(matches!(
        config.validate(),
        Err(SimError::OutOfRange {
            range: "[0.15, 0.5]",
            ..
        })
    ));
}

#[test]
fn returns_lie_on_the_true_terrain_within_noise() {
    let mut sim = Scenario::new(small());
    let frame = sim.next_frame().expect("first frame");
    assert!(
        frame.cloud.len() > 1_800,
        "most rays hit: {}",
        frame.cloud.len()
    );
    let site_from_sensor = frame.site_from_machine * frame.machine_from_sensor;
    let site = sitetwin_core::transform_cloud(&site_from_sensor, &frame.cloud);
    let worst = site
        .xyz
        .iter()
        .map(|p| {
            (f64::from(p[2]) - sim.terrain().height_at(f64::from(p[0]), f64::from(p[1]))).abs()
        })
        .fold(0.0, f64::max);
    // σ = 2 cm along steeply inclined rays: 6σ in range is < 12 cm in height.
    assert!(worst < 0.12, "worst height error {worst} m");
}
