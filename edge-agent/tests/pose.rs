//! The EKF against the simulator's ground truth: the moving loop, the grading excavator (drive-in, then
//! standing), GNSS outliers, a GNSS outage, and a machine that never moves (dual-antenna heading).
//!
//! Noise (sim defaults): GNSS σ 2 cm horizontal, 3 cm vertical at 10 Hz, 0.5 % outliers of up to 1.5 m per
//! axis; IMU at 200 Hz with σ 2 mrad/s and 0.02 m/s² per sample and turn-on biases σ 1 mrad/s and 0.03 m/s².

mod pose_harness;

use nalgebra::Point3;
use pose_harness::{grading_config, loop_scenario, run_loop, run_site, t_s, Errors};
use sitetwin_core::ekf::yaw_of;
use sitetwin_core::geodesy::site_from_geodetic;
use sitetwin_edge_agent::{PoseConfig, PoseError, PoseEstimator};
use sitetwin_sim::{GnssModel, Scenario, ScenarioConfig};

/// Per-fix 3D σ: √(2 · 2² + 3²) cm.
const FIX_SIGMA_3D_M: f64 = 0.041;

#[test]
fn the_loop_is_tracked_to_centimetres_and_a_fraction_of_a_degree() {
    for seed in [42, 7, 3] {
        let (est, early, late) = run_loop(
            loop_scenario(seed, 60.0, 0.5),
            PoseConfig::default(),
            |_| true,
            10.0,
            30.0,
        );
        eprintln!("loop seed {seed}: 10–30 s {early}\n  30–60 s {late}");
        for e in [&early, &late] {
            // Ten fixes a second smoothed by the IMU: the RMS within ¾ of one fix's 3D σ, the worst 1.5 σ.
            assert!(
                e.rms_m() < 0.75 * FIX_SIGMA_3D_M && e.max_m < 1.5 * FIX_SIGMA_3D_M,
                "seed {seed}: {e:?}"
            );
            // Tilt trades with the horizontal accelerometer bias until the machine has turned: 0.03 m/s² / g
            // = 3 mrad (0.18°) at 1σ.
            assert!(e.max_tilt_deg < 0.6, "seed {seed}: {e:?}");
        }
        // Yaw from the non-holonomic constraint at 0.5 m/s: σ 0.02 / 0.5 per update, ≈ 0.16° over 10 s of
        // 20 Hz updates; 3σ bounds it once settled, twice that while it converges.
        assert!(
            early.max_yaw_deg < 1.0 && late.max_yaw_deg < 0.5,
            "seed {seed}: {early:?} {late:?}"
        );
        assert_eq!(est.metrics().reinitialisations, 0);
    }
}

#[test]
fn the_loop_is_tracked_as_well_in_a_projected_site_frame() {
    // The site frame a JGD2011 zone IX grid (EPSG:6677) shifted to a round origin near the loop, heights
    // orthometric: the simulator makes its fixes through the grid, the EKF takes them back through it.
    let zone9 = sitetwin_core::crs::ProjectedCrs::from_epsg(6677).expect("zone IX");
    let o = sitetwin_sim::DEFAULT_SITE_ORIGIN;
    let [e, n] = zone9
        .grid_from_geodetic(o.lat_deg, o.lon_deg)
        .expect("projects");
    let site_crs = sitetwin_core::crs::SiteCrs {
        epsg: 6677,
        origin_easting_m: (e / 100.0).round() * 100.0,
        origin_northing_m: (n / 100.0).round() * 100.0,
        origin_height_m: 3.0,
        geoid_separation_m: 36.71,
    };
    let sim = Scenario::new(ScenarioConfig {
        site_crs: Some(site_crs),
        ..loop_scenario(42, 60.0, 0.5).config().clone()
    });
    let pose = PoseConfig {
        site_crs: Some(site_crs),
        ..PoseConfig::default()
    };
    let (est, early, late) = run_loop(sim, pose, |_| true, 10.0, 30.0);
    eprintln!("loop in EPSG:6677: 10–30 s {early}\n  30–60 s {late}");
    for e in [&early, &late] {
        assert!(
            e.rms_m() < 0.75 * FIX_SIGMA_3D_M && e.max_m < 1.5 * FIX_SIGMA_3D_M,
            "{e:?}"
        );
    }
    assert!(
        early.max_yaw_deg < 1.0 && late.max_yaw_deg < 0.5,
        "{early:?} {late:?}"
    );
    assert_eq!(est.metrics().dropped_inputs, 0);
    // A site_crs that is no grid is refused when the estimator starts.
    let geographic = PoseConfig {
        site_crs: Some(sitetwin_core::crs::SiteCrs {
            epsg: 4326,
            ..site_crs
        }),
        ..PoseConfig::default()
    };
    assert!(PoseEstimator::new(geographic).is_err_and(|e| e.to_string().contains("EPSG:4326")));
}

#[test]
fn the_grading_excavator_drives_in_then_holds_its_pose_standing() {
    let (est, driving, standing) = run_site(
        grading_config(5, 60.0),
        PoseConfig::default(),
        |_| true,
        |_, _, _, _| {},
        8.0,
        16.0,
    );
    eprintln!(
        "grading: 8–16 s {driving}\n  16–60 s {standing}\n  {:?}",
        est.metrics()
    );
    assert!(
        driving.max_m < 1.5 * FIX_SIGMA_3D_M && standing.rms_m() < 0.5 * FIX_SIGMA_3D_M,
        "{standing:?}"
    );
    assert!(standing.max_m < FIX_SIGMA_3D_M, "{standing:?}");
    // Yaw comes from the 6 m straight drive-in (NHC at up to 0.6 m/s) and is then held by the standstill
    // updates (the gyro bias is learned, so yaw drifts only by angle random walk: 0.15 mrad/√s · √45 s = 1 mrad).
    assert!(
        driving.max_yaw_deg < 0.6 && standing.max_yaw_deg < 0.5,
        "{driving:?} {standing:?}"
    );
    assert!(standing.max_tilt_deg < 0.3, "{standing:?}");
    assert!(
        est.metrics().standstill_updates > 300,
        "{:?}",
        est.metrics()
    );
    // The covariance it would publish: position σ near the fixes' averaged noise, yaw σ the filter's own.
    let c = est.pose_covariance().expect("running");
    let sigma = |k: usize| c[k * 7].sqrt();
    eprintln!(
        "  σ x {:.3} m, z {:.3} m, yaw {:.3}°",
        sigma(0),
        sigma(2),
        sigma(5).to_degrees()
    );
    assert!(sigma(0) < 0.02 && sigma(2) < 0.03 && sigma(5) < 0.5f64.to_radians());
    assert!((0..6).all(|i| (0..6).all(|k| (c[i * 6 + k] - c[k * 6 + i]).abs() < 1e-12)));
}

#[test]
fn standstill_updates_stop_the_yaw_drifting_on_the_gyro_bias() {
    let yaw_at_end = |pose: PoseConfig| {
        let (est, _, standing) = run_site(
            grading_config(5, 120.0),
            pose,
            |_| true,
            |_, _, _, _| {},
            8.0,
            110.0,
        );
        (est, standing.max_yaw_deg)
    };
    let (held, held_deg) = yaw_at_end(PoseConfig::default());
    let off = PoseConfig {
        standstill_speed_m_s: 0.0,
        ..PoseConfig::default()
    };
    let (_, drift_deg) = yaw_at_end(off);
    eprintln!("yaw at 110–120 s: {held_deg:.3}° with standstill updates, {drift_deg:.3}° without");
    let bias_z = held.state().map_or(0.0, |s| s.gyro_bias_rad_s.z);
    // Without them, the unobservable yaw integrates whatever gyro bias the drive-in left unlearned.
    assert!(
        held_deg < 0.5 && drift_deg > 2.0 * held_deg,
        "{held_deg} {drift_deg} (bias z {bias_z})"
    );
}

#[test]
fn outliers_are_gated_out_and_good_fixes_kept() {
    let config = ScenarioConfig {
        seed: 11,
        duration_s: 60.0,
        points_per_frame: 10,
        gnss: GnssModel {
            outlier_probability: 0.05,
            ..GnssModel::default()
        },
        ..ScenarioConfig::default()
    };
    let mut sim = Scenario::new(config.clone());
    let mut est = PoseEstimator::new(PoseConfig::default()).expect("valid");
    let (mut big, mut big_rejected, mut good, mut good_rejected) = (0, 0, 0, 0);
    let mut errors = Errors::default();
    while let Some(f) = sim.next_frame() {
        let before = est.metrics().gnss_rejected;
        est.ingest_sim_streams(f.gnss.as_slice(), &f.imu);
        let started = est.state().is_some() && t_s(f.stamp_ns) > 5.0;
        if let (Some(fix), true) = (f.gnss, started) {
            let antenna = f.site_from_machine * Point3::from(Scenario::MACHINE_FROM_ANTENNA_M);
            let error_m =
                (site_from_geodetic(&config.site_origin, &fix.position) - antenna.coords).norm();
            let rejected = est.metrics().gnss_rejected > before;
            // Beyond 0.3 m (7σ of a 3D fix) an outlier must go; within 3σ a fix must stay.
            if error_m > 0.3 {
                big += 1;
                big_rejected += usize::from(rejected);
            } else if !fix.is_outlier && error_m < 3.0 * FIX_SIGMA_3D_M {
                good += 1;
                good_rejected += usize::from(rejected);
            }
            errors.add(
                &est.site_from_machine_at(f.stamp_ns).expect("running"),
                &f.site_from_machine,
            );
        }
    }
    eprintln!("outliers: {big_rejected}/{big} big rejected, {good_rejected}/{good} good rejected; {errors}");
    assert!(big >= 15 && big_rejected == big, "{big_rejected}/{big}");
    assert!(good_rejected * 100 <= good, "{good_rejected}/{good}");
    assert!(errors.max_m < 1.5 * FIX_SIGMA_3D_M, "{errors:?}");
}

#[test]
fn a_five_second_gnss_outage_while_driving_drifts_boundedly_and_recovers() {
    let outage = |f: &sitetwin_sim::GnssFix| !(30.0..35.0).contains(&t_s(f.stamp_ns));
    let (_, _, during) = run_loop(
        loop_scenario(42, 35.0, 0.5),
        PoseConfig::default(),
        outage,
        30.0,
        0.0,
    );
    let (_, _, after) = run_loop(
        loop_scenario(42, 45.0, 0.5),
        PoseConfig::default(),
        outage,
        37.0,
        0.0,
    );
    eprintln!("outage: 30–35 s {during}\n  from 37 s {after}");
    // Dead reckoning with learned biases and the non-holonomic constraint: a residual accelerometer error of
    // δa ≈ 0.01 m/s² along track gives ½ δa t² ≈ 0.13 m at 5 s; lateral drift is held by the constraint.
    assert!(during.max_m < 0.2, "{during:?}");
    assert!(after.max_m < 1.5 * FIX_SIGMA_3D_M, "{after:?}");
    assert!(during.max_yaw_deg < 0.5, "{during:?}");
}

#[test]
fn a_ten_second_gnss_outage_while_standing_barely_moves_the_pose() {
    let outage = |f: &sitetwin_sim::GnssFix| !(30.0..40.0).contains(&t_s(f.stamp_ns));
    let (est, _, during) = run_site(
        grading_config(5, 40.0),
        PoseConfig::default(),
        outage,
        |_, _, _, _| {},
        30.0,
        0.0,
    );
    eprintln!("standing outage: 30–40 s {during}\n  {:?}", est.metrics());
    // Zero-velocity updates hold the position and the learned gyro bias the yaw: what error there is was
    // already in the estimate when the fixes stopped.
    assert!(
        during.max_m < FIX_SIGMA_3D_M && during.max_yaw_deg < 0.1,
        "{during}"
    );
}

#[test]
fn a_machine_that_never_moves_needs_a_heading() {
    let mut site = grading_config(9, 20.0);
    site.excavators[0].drive_in_m = 0.0;
    // Single antenna only: yaw never shows, so the estimator says so instead of guessing.
    let (mut est, mut answered) = (PoseEstimator::new(PoseConfig::default()).expect("valid"), 0);
    let id = site.excavators[0].id.clone();
    let sim = sitetwin_sim::site::SiteSim::new(site.clone())
        .expect("site")
        .only(&[id.as_str()])
        .expect("sensor");
    for f in sim {
        est.ingest_sim_streams(&f.gnss, &f.imu);
        match est.site_from_machine_at(f.stamp_ns) {
            Err(PoseError::NotInitialised { .. }) => {}
            other => answered += usize::from(other.is_ok()),
        }
    }
    assert_eq!(answered, 0);
    // A dual-antenna receiver's heading (σ 0.3°, 10 Hz, made here from the truth) starts and holds it.
    let mut noise = 0x2545_f491_4f6c_dd1du64;
    let mut heading = |est: &mut PoseEstimator,
                       gnss: &[sitetwin_sim::GnssFix],
                       _: &[_],
                       truth: &sitetwin_core::Iso3| {
        for fix in gnss {
            noise ^= noise << 13;
            noise ^= noise >> 7;
            noise ^= noise << 17;
            let u = (noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5; // uniform, σ = 1/√12
            let sigma = 0.3f64.to_radians();
            est.ingest_heading(
                fix.stamp_ns,
                yaw_of(&truth.rotation) + u * sigma * 12f64.sqrt(),
                sigma,
            );
        }
    };
    let (est, _, standing) = run_site(
        site,
        PoseConfig::default(),
        |_| true,
        &mut heading,
        1.0,
        0.0,
    );
    eprintln!("heading: {standing}\n  {:?}", est.metrics());
    // 10 headings a second of σ 0.3°, averaged: well below one heading's σ.
    assert!(
        standing.max_yaw_deg < 0.3 && standing.max_m < FIX_SIGMA_3D_M,
        "{standing:?}"
    );
}

#[test]
fn the_simulated_dual_antenna_heading_fixes_yaw_from_the_drive_in_on() {
    // The preset's receiver has two antennas (heading σ 0.1°, with every fix), as machine-control
    // kits do; the agent feeds each heading with its fix.
    let mut site = grading_config(5, 40.0);
    site.excavators[0].gnss.heading_sigma_deg = 0.1;
    let feed = |est: &mut PoseEstimator, gnss: &[sitetwin_sim::GnssFix], _: &[_], _: &_| {
        // As the agent does: headings refine a running filter; the start stays the course over
        // ground (a heading start at the first fix levels on an accelerating machine's specific
        // force, 1° off, and the filter restarts).
        if est.state().is_none() {
            return;
        }
        for fix in gnss {
            if let Some(yaw) = fix.heading_rad {
                est.ingest_heading(fix.stamp_ns, yaw, fix.heading_sigma_rad);
            }
        }
    };
    let (est, driving, standing) = run_site(site, PoseConfig::default(), |_| true, feed, 8.0, 16.0);
    eprintln!(
        "dual antenna: 8–16 s {driving}\n  16–40 s {standing}\n  {:?}",
        est.metrics()
    );
    // 10 headings a second of σ 0.1° once running, where one antenna leaves yaw to the
    // non-holonomic updates (≤ 0.6° while driving in): 3σ of one heading. Position stays within
    // the single-antenna bounds.
    assert!(
        driving.max_yaw_deg < 0.3 && standing.max_yaw_deg < 0.3,
        "{driving:?} {standing:?}"
    );
    assert!(driving.max_m < 1.5 * FIX_SIGMA_3D_M && standing.max_m < FIX_SIGMA_3D_M);
    assert!(est.metrics().headings_accepted > 300, "{:?}", est.metrics());
    // Known: during the drive-in the filter still gates out runs of fixes and restarts (2 restarts,
    // ~40 fixes on seed 5) before 8 s; each restart keeps its yaw. Bounded here, not yet fixed.
    assert!(est.metrics().reinitialisations <= 3, "{:?}", est.metrics());
}

/// Regression: before fixes were screened at the start, one outlier among the first fixes passed the 1 m
/// baseline at once and set the initial yaw from it (180° off on seed 11's loop with 5 % outliers).
#[test]
fn an_outlier_among_the_first_fixes_does_not_set_the_initial_yaw() {
    use sitetwin_core::geodesy::geodetic_from_site;
    let mut sim = loop_scenario(42, 20.0, 0.5);
    let origin = sim.config().site_origin;
    let mut est = PoseEstimator::new(PoseConfig::default()).expect("valid");
    let mut errors = Errors::default();
    while let Some(mut f) = sim.next_frame() {
        if let Some(fix) = f.gnss.as_mut().filter(|_| f.index == 3) {
            let site = site_from_geodetic(&origin, &fix.position);
            fix.position =
                geodetic_from_site(&origin, &(site + nalgebra::Vector3::new(-1.4, 1.2, 0.5)));
        }
        est.ingest_sim_streams(f.gnss.as_slice(), &f.imu);
        if t_s(f.stamp_ns) >= 10.0 {
            errors.add(
                &est.site_from_machine_at(f.stamp_ns).expect("running"),
                &f.site_from_machine,
            );
        }
    }
    eprintln!("outlier at start: {errors}");
    assert!(
        errors.max_yaw_deg < 1.0 && errors.max_m < 1.5 * FIX_SIGMA_3D_M,
        "{errors}"
    );
    assert_eq!(est.metrics().reinitialisations, 0);
}
