//! The kinematic self-filter against the simulator's per-point labels, on the grading scenario: what the
//! machine knows (measured joints, nominal extrinsic with the scenario's 2 cm / 0.5° error) must remove its
//! arm and bucket and keep the ground.

use sitetwin_core::selffilter::{excavator_links, self_filter};
use sitetwin_sim::site::SiteSim;
use sitetwin_sim::Part;

/// Padding around each link: the nominal extrinsic's error (2 cm + 0.5° at up to 8 m ≈ 9 cm), joint noise
/// and range noise (σ 2 cm).
const PADDING_M: f64 = 0.15;

#[test]
fn the_grading_machine_removes_its_arm_and_bucket_and_keeps_the_ground() {
    let mut sim = SiteSim::named("grading", 5, Some(60.0)).expect("preset");
    let model = sim.world().excavators[0].config.model.clone();
    let radii = model.link_radius_m;
    let mut link_points = [0u64; 4];
    let mut link_removed = [0u64; 4];
    let (mut ground_outside, mut ground_outside_kept) = (0u64, 0u64);
    while let Some(f) = sim.next_frame() {
        if f.index < 150 || f.index % 5 != 0 {
            continue; // after the drive-in, every fifth frame
        }
        // What the machine knows: the latest joint reading and its configured extrinsic.
        let Some(reading) = f.joints.last() else {
            continue;
        };
        let known = excavator_links(&model.machine_from_links(reading.measured_rad), &radii);
        let result = self_filter(&f.cloud, &f.machine_from_sensor_nominal, &known, PADDING_M);
        // The truth: where the links really are, through the true joints and extrinsic.
        let truth = excavator_links(&model.machine_from_links(reading.true_rad), &radii);
        for ((p, part), keep) in f.cloud.xyz.iter().zip(&f.parts).zip(&result.keep) {
            match part {
                Part::MachineLink { link, .. } => {
                    let k = usize::from(*link);
                    link_points[k] += 1;
                    link_removed[k] += u64::from(!keep);
                }
                Part::Other => {
                    let q = f.machine_from_sensor
                        * nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                    if !truth.iter().any(|s| s.contains(&q, PADDING_M)) {
                        ground_outside += 1;
                        ground_outside_kept += u64::from(*keep);
                    }
                }
                Part::MachineBody { .. } => {}
            }
        }
    }
    let share = |removed: u64, total: u64| removed as f64 / total.max(1) as f64;
    let arm_bucket = share(
        link_removed[2] + link_removed[3],
        link_points[2] + link_points[3],
    );
    assert!(
        link_points[2] + link_points[3] > 1_000,
        "arm and bucket points: {link_points:?}"
    );
    assert!(
        arm_bucket >= 0.995,
        "arm and bucket removed: {arm_bucket:.4} ({link_removed:?} of {link_points:?})"
    );
    let kept = share(ground_outside_kept, ground_outside);
    eprintln!(
        "boom {:.4}, arm+bucket {arm_bucket:.4} removed of {link_points:?}; ground kept {kept:.4} of {ground_outside}",
        share(link_removed[1], link_points[1])
    );
    assert!(ground_outside > 100_000);
    assert!(
        kept >= 0.99,
        "ground outside the padded links kept: {kept:.4}"
    );
}
