//! A real `sensor_msgs/msg/PointCloud2` as it travels on DDS (`tests/data/real/pointcloud2_cdr.bin`, from
//! the Cloudini project): the CDR reader must decode it and its points must be a plausible LiDAR frame.

use sitetwin_formats::ros2::{PointCloud2, Ros2Message};

#[path = "../src/test_data.rs"]
mod test_data;

#[test]
fn the_real_dds_pointcloud2_decodes_to_a_plausible_lidar_frame() {
    let path = test_data::real_data("pointcloud2_cdr.bin");
    let bytes = std::fs::read(&path).expect("real test file");
    let msg = PointCloud2::decode_cdr(&bytes).expect("a PointCloud2 in CDR");
    let n = (msg.width * msg.height) as usize;
    assert!(n > 10_000, "{n} points");
    assert_eq!(msg.row_step, msg.width * msg.point_step);
    assert_eq!(msg.data.len(), msg.row_step as usize * msg.height as usize);
    let names: Vec<&str> = msg.fields.iter().map(|f| f.name.as_str()).collect();
    for name in ["x", "y", "z"] {
        assert!(names.contains(&name), "fields {names:?}");
    }
    let points = msg.to_xyzi().expect("x y z");
    assert_eq!(points.xyz.len(), n);
    let finite: Vec<&[f32; 3]> = points
        .xyz
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .collect();
    assert!(
        finite.len() as f64 > 0.9 * n as f64,
        "{} of {n} finite",
        finite.len()
    );
    // A ground vehicle's LiDAR: ranges from a few metres to a few hundred.
    let max_range = finite
        .iter()
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .fold(0.0f32, f32::max);
    assert!((5.0..500.0).contains(&max_range), "max range {max_range} m");
    // Its `timestamp` field (float64 seconds since the epoch, the Hesai/RoboSense convention)
    // becomes each point's offset from the header stamp: one sweep, ≤ 0.2 s.
    let t = points.time_offset_s.as_deref().expect("per-point time");
    let (lo, hi) = t
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    assert!(hi - lo > 0.0 && hi - lo <= 0.2, "time span {lo}..{hi} s");
    assert!(lo.abs() <= 0.2 && hi.abs() <= 0.2, "offsets {lo}..{hi} s");
    let datatypes: Vec<u8> = msg.fields.iter().map(|f| f.datatype).collect();
    eprintln!("time offsets {lo}..{hi} s, datatypes {datatypes:?}");
    eprintln!(
        "{n} points, fields {names:?}, point_step {}, frame {:?}, stamp {} ns, max range {max_range:.1} m",
        msg.point_step, msg.header.frame_id, msg.header.stamp_ns
    );
}
