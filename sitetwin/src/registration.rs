//! How the hub registered the sources it registers from spheres, for the demo's and replay's summaries:
//! JSON (`"registration"`) and the printed lines, with the error against the simulator's truth where the
//! run has one.

use sitetwin_core::registration::targets::{span_error_m, SurveyedSphere};
use sitetwin_core::Iso3;
use sitetwin_fusion_hub::calibration::SourceCalibration;
use std::fmt::{self, Write as _};

/// One entry per registered (or failed) source. `truth` holds true `site_from_lidar` poses by source.
pub fn to_json(
    calibrations: &[SourceCalibration],
    spheres: &[SurveyedSphere],
    truth: &[(String, Iso3)],
) -> serde_json::Value {
    let entries: Vec<serde_json::Value> = calibrations
        .iter()
        .map(|c| {
            let true_pose = truth.iter().find(|(s, _)| *s == c.source).map(|(_, p)| p);
            let error = |pose: &Iso3| true_pose.map(|t| span_error_m(pose, t, spheres));
            let mut entry = serde_json::json!({
                "source": c.source,
                "method": "spheres",
                "frames": c.frames,
                "registered": c.outcome.is_ok(),
                "nominal_error_vs_truth_m": error(&c.nominal_site_from_lidar),
            });
            match &c.outcome {
                Ok(reg) => {
                    let (moved_m, turned_deg) = correction(c);
                    entry["rms_m"] = reg.rms_m.into();
                    entry["correction_m"] = moved_m.into();
                    entry["correction_deg"] = turned_deg.into();
                    entry["error_vs_truth_m"] = error(&reg.site_from_lidar).into();
                    entry["degeneracies"] =
                        reg.degeneracies.iter().map(|d| d.to_string()).collect();
                    entry["missing"] = reg.missing.iter().map(|(id, _)| id.clone()).collect();
                    entry["spheres"] = reg
                        .spheres
                        .iter()
                        .map(|s| {
                            serde_json::json!({
                                "id": s.id,
                                "residual_m": s.residual_m,
                                "inliers": s.inliers,
                                "fit_rms_m": s.fit_rms_m,
                                "radius_m": s.radius_m,
                                "used": s.used,
                            })
                        })
                        .collect();
                }
                Err(reason) => entry["reason"] = reason.clone().into(),
            }
            entry
        })
        .collect();
    entries.into()
}

/// `  register   <source>: …` lines, one per source, with each sphere's residual in mm.
pub fn write_lines(
    f: &mut impl fmt::Write,
    calibrations: &[SourceCalibration],
    spheres: &[SurveyedSphere],
    truth: &[(String, Iso3)],
) -> fmt::Result {
    for c in calibrations {
        let true_pose = truth.iter().find(|(s, _)| *s == c.source).map(|(_, p)| p);
        match &c.outcome {
            Ok(reg) => {
                let mut residuals = String::new();
                for s in &reg.spheres {
                    let mark = if s.used { "" } else { " left out" };
                    write!(residuals, " {} {:.1}{mark}", s.id, s.residual_m * 1e3)?;
                }
                let (moved_m, turned_deg) = correction(c);
                write!(
                    f,
                    "  register   {} from {} spheres (residual mm:{residuals}; RMS {:.1} mm), corrected {:.0} mm / {:.2}°",
                    c.source,
                    reg.spheres.iter().filter(|s| s.used).count(),
                    reg.rms_m * 1e3,
                    moved_m * 1e3,
                    turned_deg
                )?;
                if let Some(t) = true_pose {
                    write!(
                        f,
                        "; site error vs truth {:.1} mm (nominal {:.0} mm)",
                        span_error_m(&reg.site_from_lidar, t, spheres) * 1e3,
                        span_error_m(&c.nominal_site_from_lidar, t, spheres) * 1e3
                    )?;
                }
                writeln!(f)?;
            }
            Err(reason) => writeln!(
                f,
                "  register   {}: not registered, nominal extrinsic used ({reason})",
                c.source
            )?,
        }
    }
    Ok(())
}

/// How far the registration moved and turned the source from its nominal extrinsic (m, degrees).
fn correction(c: &SourceCalibration) -> (f64, f64) {
    let pose = c.site_from_lidar();
    let nominal = &c.nominal_site_from_lidar;
    (
        (pose.translation.vector - nominal.translation.vector).norm(),
        pose.rotation.angle_to(&nominal.rotation).to_degrees(),
    )
}
