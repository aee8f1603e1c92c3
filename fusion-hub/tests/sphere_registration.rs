//! Sphere registration of the `loading` scenario's masts against the simulator's truth. Each mast's
//! nominal extrinsic is 3 cm / 0.5° off (≈ 0.2 m at the far side of the spheres); registered from the
//! surveyed spheres its site frame must come within 5 mm of truth over the area the spheres span.

use sitetwin_core::registration::targets::{span_error_m, SurveyedSphere};
use sitetwin_core::Iso3;
use sitetwin_fusion_hub::calibration::{CalibrationConfig, Calibrator, SourceCalibration, Step};
use sitetwin_sim::site::{preset, SiteSim};

struct Conditions {
    range_noise_m: f64,
    survey_noise_m: f64,
}

/// Runs the masts of `loading` through the calibrator; per mast its outcome, nominal and true pose.
fn register_masts(
    seed: u64,
    c: &Conditions,
) -> (Vec<(SourceCalibration, Iso3, Iso3)>, Vec<SurveyedSphere>) {
    let mut config = preset("loading", seed).expect("loading scenario");
    // Long enough for the sparse Mid-360's 60 frames at a 2 s scan; the loop stops once all resolve.
    config.duration_s = 150.0;
    config.survey_noise_m = c.survey_noise_m;
    for mast in &mut config.masts {
        mast.lidar.range_noise_m = c.range_noise_m;
    }
    let masts: Vec<String> = config.masts.iter().map(|m| m.id.clone()).collect();
    let refs: Vec<&str> = masts.iter().map(String::as_str).collect();
    let mut sim = SiteSim::new(config)
        .expect("sim")
        .only(&refs)
        .expect("masts");
    let spheres: Vec<SurveyedSphere> = sim
        .world()
        .survey()
        .into_iter()
        .map(|(s, p)| SurveyedSphere {
            id: s.id,
            site_m: p.coords.into(),
            radius_m: s.radius_m,
        })
        .collect();
    let mut calibrator = Calibrator::new(CalibrationConfig {
        sphere_sources: masts.clone(),
        spheres: spheres.clone(),
        ..CalibrationConfig::default()
    });
    let mut out = Vec::new();
    while let Some(frame) = sim.next_frame() {
        let nominal = frame.site_from_machine * frame.machine_from_sensor_nominal;
        let truth = frame.site_from_machine * frame.machine_from_sensor;
        if let Step::Resolved(done) = calibrator.observe(&frame.source, &nominal, &frame.cloud.xyz)
        {
            out.push((done, nominal, truth));
        }
        if out.len() == masts.len() {
            break;
        }
    }
    (out, spheres)
}

/// Site error per mast (source name, m), printing each mast's residuals.
fn errors(c: &Conditions) -> Vec<(String, f64)> {
    let (results, spheres) = register_masts(42, c);
    let masts = preset("loading", 42).map_or(0, |c| c.masts.len());
    assert_eq!(results.len(), masts, "every mast resolves");
    results
        .iter()
        .map(|(done, nominal, truth)| {
            let nominal_error = span_error_m(nominal, truth, &spheres);
            assert!(
                nominal_error > 0.05,
                "the nominal extrinsic must be off for this test"
            );
            let reg = done
                .outcome
                .as_ref()
                .unwrap_or_else(|e| panic!("{}: {e}", done.source));
            let error = span_error_m(&reg.site_from_lidar, truth, &spheres);
            let residuals: Vec<String> = reg
                .spheres
                .iter()
                .map(|s| format!("{} {:.1} mm ({} pts)", s.id, s.residual_m * 1e3, s.inliers))
                .collect();
            eprintln!(
                "[{} cm noise, {} mm survey] {}: site error {:.1} mm (nominal {:.0} mm) after {} frames; {}",
                c.range_noise_m * 1e2,
                c.survey_noise_m * 1e3,
                done.source,
                error * 1e3,
                nominal_error * 1e3,
                done.frames,
                residuals.join(", ")
            );
            assert!(
                reg.spheres.iter().filter(|s| s.used).count() >= 4,
                "{}",
                done.source
            );
            (done.source.clone(), error)
        })
        .collect()
}

/// The condition, 1 cm range noise, with an exact survey so the figure is the registration's
/// own: every mast within 5 mm, the stand's sparse Mid-360 too (it gathers the full 60-frame budget,
/// 74–218 points on its spheres; after the former 30 it had 35–46 and was 6.9 mm off).
#[test]
fn loading_masts_register_from_spheres_within_5_mm_of_truth() {
    for (source, error) in errors(&Conditions {
        range_noise_m: 0.01,
        survey_noise_m: 0.0,
    }) {
        assert!(error < 0.005, "{source}: site error {error} m");
    }
}

/// The survey's own 2 mm per axis on top: every mast within 1 cm.
#[test]
fn loading_masts_register_with_the_survey_noise_within_1_cm() {
    for (source, error) in errors(&Conditions {
        range_noise_m: 0.01,
        survey_noise_m: 0.002,
    }) {
        assert!(error < 0.01, "{source}: site error {error} m");
    }
}

/// The simulator's own 2 cm sensor noise: every mast within 2 cm, from ≈ 0.2–0.3 m nominal.
#[test]
fn loading_masts_register_at_the_sensors_2_cm_noise_within_2_cm() {
    for (source, error) in errors(&Conditions {
        range_noise_m: 0.02,
        survey_noise_m: 0.002,
    }) {
        assert!(error < 0.02, "{source}: site error {error} m");
    }
}
