//! The alignment on a mast scan rendered by the simulator: its rays, occlusions, formwork, scaffolding and
//! workers, which the synthetic scans of core's tests lack.

use nalgebra::{Point3, Translation3, UnitQuaternion};
use rand::SeedableRng;
use sitetwin_core::columns::{
    align_column_area, confine, height_robust, offset_shells, AlignmentConfig, ColumnModel,
    HeightConfig, Section,
};
use sitetwin_core::Iso3;
use sitetwin_sim::site::{preset, World};
use sitetwin_sim::ColumnShape;

fn models(world: &World) -> Vec<ColumnModel> {
    world
        .columns
        .iter()
        .map(|c| ColumnModel {
            id: c.id.clone(),
            global_id: String::new(),
            base_site_m: [c.x_m, c.y_m, world.terrain().height_at(c.x_m, c.y_m)],
            yaw_rad: 0.0,
            section: match c.shape {
                ColumnShape::Rect { width_m, depth_m } => Section::Rect { width_m, depth_m },
                ColumnShape::Round { diameter_m } => Section::Round { diameter_m },
            },
            design_height_m: c.design_height_m,
        })
        .collect()
}

/// Mast `mast_col3` of the columns scenario at 65 h, its registration off by 0.2 mrad of roll (the 3 mm
/// across the column area the sphere registration left in the demo): the alignment takes the tilt out at
/// every column, within 0.6 mm, and moves nothing sideways. Before the registered start and the robust
/// weights it slid this cloud 57 mm along y onto the formwork and was refused, leaving the tilt.
#[test]
fn a_simulated_mast_scan_is_levelled_and_not_slid() {
    let config = preset("columns", 42).expect("the columns preset");
    let mast = config
        .masts
        .iter()
        .find(|m| m.id == "mast_col3")
        .expect("mast_col3")
        .clone();
    let mut world = World::new(config);
    world.advance_to(65.0 * 3600.0);
    let ground = world
        .terrain()
        .height_at(mast.position_m[0], mast.position_m[1]);
    let site_from_sensor = Iso3::from_parts(
        Translation3::new(mast.position_m[0], mast.position_m[1], ground),
        UnitQuaternion::from_euler_angles(0.0, 0.0, mast.yaw_deg.to_radians()),
    ) * Iso3::from_parts(
        Translation3::new(0.0, 0.0, mast.height_m),
        UnitQuaternion::from_euler_angles(0.0, mast.pitch_down_deg.to_radians(), 0.0),
    );
    let models = models(&world);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let per_frame = mast.lidar.points_per_frame();
    let scene = world.scene().clone();
    let tilt = Iso3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_euler_angles(0.0, 0.0002, 0.0),
    );
    let site_from_sensor_registered = site_from_sensor * tilt;
    let mut xyz = Vec::new();
    for k in 0..3u64 {
        let cloud = mast.lidar.scan(
            &scene,
            &site_from_sensor,
            k * per_frame as u64,
            per_frame,
            &mut rng,
        );
        xyz.extend(cloud.xyz.iter().map(|p| {
            let q = site_from_sensor_registered
                * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            [q.x, q.y, q.z]
        }));
    }
    // The tops this mast alone measures, as the analysis once bounded the faces with.
    let tops: Vec<f64> = models
        .iter()
        .map(|m| {
            let shells = offset_shells(m, 0.03);
            let c = confine(m, &shells, &xyz);
            height_robust(&c, &shells, m.design_height_m, &HeightConfig::default()).height_m
        })
        .collect();
    let a = align_column_area(&models, &tops, &xyz, &AlignmentConfig::default());
    assert!(a.applied, "{a:?}");
    // Site from the tilted cloud is the truth's error undone: compare where each base lands.
    let error = site_from_sensor_registered * site_from_sensor.inverse();
    let back = a.aligned_from_site * error;
    for m in &models {
        let p = Point3::from(m.base_site_m);
        let miss = back * p - p;
        assert!(
            miss.z.abs() < 0.0006,
            "{}: {:.2} mm high",
            m.id,
            miss.z * 1e3
        );
        assert!(
            miss.xy().norm() < 0.002,
            "{}: {:.1} mm aside",
            m.id,
            miss.xy().norm() * 1e3
        );
    }
}
