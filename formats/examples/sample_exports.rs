//! Writes one sample of every export this crate makes, for third-party readers to check:
//! `site.mcap` (a ROS 2 bag with every message type), `cloud.ply` (the first `/lidar/points`
//! cloud), `columns.ifc` and `design.xml` (LandXML).
//!
//! ```text
//! cargo run -p sitetwin-formats --example sample_exports -- /tmp/exports
//! python3 tests/python/check_bag.py /tmp/exports/site.mcap \
//!     --reference-ply /tmp/exports/cloud.ply --topic /lidar/points
//! ```

use sitetwin_core::PointCloud;
use sitetwin_formats::ifc::{write_ifc_columns, ColumnShape, IfcColumnSpec};
use sitetwin_formats::landxml::{grid_tin, write_landxml};
use sitetwin_formats::ros2::*;
use sitetwin_formats::write_ply_binary;
use std::path::PathBuf;

/// 2026-01-05T08:00:00Z, the stamp of the first message.
const START_NS: i64 = 1_767_600_000_000_000_000;

/// A lidar sweep of `n` points on a 20 m ring, heights and intensities varying.
fn sweep(k: u32, n: u32) -> (Vec<[f32; 3]>, Vec<f32>, Vec<f32>) {
    let (mut xyz, mut intensity, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let a = std::f32::consts::TAU * i as f32 / n as f32;
        let r = 20.0 + 0.37 * (7.0 * a + k as f32).sin();
        xyz.push([r * a.cos(), r * a.sin(), -1.8 + 0.013 * i as f32 % 0.9]);
        intensity.push((i * 37 % 255) as f32 + 0.5);
        t.push(0.1 * i as f32 / n as f32);
    }
    (xyz, intensity, t)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: sample_exports <out-dir>")?,
    );
    std::fs::create_dir_all(&out)?;
    let mut bag = BagWriter::create(&out.join("site.mcap"))?;
    let lidar_mount = TransformStamped {
        header: Header::new(START_NS, "base_link"),
        child_frame_id: "lidar_front".into(),
        transform: Transform {
            translation: Vector3 {
                x: 1.2,
                y: 0.0,
                z: 2.4,
            },
            rotation: Quaternion::IDENTITY,
        },
    };
    bag.write(
        "/tf_static",
        START_NS,
        &TFMessage {
            transforms: vec![lidar_mount],
        },
    )?;
    for k in 0..5u32 {
        let stamp_ns = START_NS + i64::from(k) * 100_000_000;
        let yaw_rad = 0.05 * f64::from(k);
        let rotation = Quaternion {
            x: 0.0,
            y: 0.0,
            z: (yaw_rad / 2.0).sin(),
            w: (yaw_rad / 2.0).cos(),
        };
        let (xyz, intensity, t) = sweep(k, 2048);
        let header = Header::new(stamp_ns, "lidar_front");
        let cloud = PointCloud2::from_xyzi(header, &xyz, Some(&intensity), Some(&t))?;
        if k == 0 {
            let ply = write_ply_binary(&PointCloud {
                xyz,
                intensity: Some(intensity),
            });
            std::fs::write(out.join("cloud.ply"), ply)?;
        }
        bag.write("/lidar/points", stamp_ns, &cloud)?;
        let imu = Imu {
            header: Header::new(stamp_ns, "imu"),
            orientation: rotation,
            orientation_covariance: [1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-3],
            angular_velocity: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.5,
            },
            linear_acceleration: Vector3 {
                x: 0.1,
                y: 0.0,
                z: 9.81,
            },
            ..Imu::default()
        };
        bag.write("/imu", stamp_ns, &imu)?;
        let fix = NavSatFix {
            header: Header::new(stamp_ns, "gnss"),
            status: NavSatStatus {
                status: NavSatStatus::STATUS_GBAS_FIX,
                service: NavSatStatus::SERVICE_GPS,
            },
            latitude: 47.397_742 + 1e-7 * f64::from(k),
            longitude: 8.545_594,
            altitude: 488.2,
            position_covariance: [4e-4, 0.0, 0.0, 0.0, 4e-4, 0.0, 0.0, 0.0, 9e-4],
            position_covariance_type: NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN,
        };
        bag.write("/gnss/fix", stamp_ns, &fix)?;
        let pose = PoseStamped {
            header: Header::new(stamp_ns, "site"),
            pose: Pose {
                position: Point {
                    x: 100.0 + f64::from(k),
                    y: 50.0,
                    z: 12.0,
                },
                orientation: rotation,
            },
        };
        bag.write("/machine/pose", stamp_ns, &pose)?;
        let joints = JointState {
            header: Header::new(stamp_ns, ""),
            name: ["swing", "boom", "arm", "bucket"]
                .map(String::from)
                .to_vec(),
            position: vec![yaw_rad, -0.4, 1.1, 0.6],
            velocity: vec![0.5, 0.0, 0.0, 0.0],
            effort: vec![],
        };
        bag.write("/joint_states", stamp_ns, &joints)?;
    }
    bag.finish()?;

    let columns = [
        IfcColumnSpec {
            id: "C1".into(),
            global_id: String::new(),
            shape: ColumnShape::Rect {
                width_m: 0.4,
                depth_m: 0.6,
            },
            base_m: [12.0, 5.5, 100.25],
            height_m: 3.2,
            yaw_rad: 0.0,
        },
        IfcColumnSpec {
            id: "C2".into(),
            global_id: String::new(),
            shape: ColumnShape::Round { diameter_m: 0.5 },
            base_m: [18.0, 5.5, 100.25],
            height_m: 3.2,
            yaw_rad: 0.0,
        },
    ];
    std::fs::write(
        out.join("columns.ifc"),
        write_ifc_columns("sample site", &columns, START_NS / 1_000_000_000)?,
    )?;
    let pad = grid_tin("design_pad", 0.0, 0.0, 40.0, 30.0, 2.0, |x, y| {
        100.0 + 0.01 * x - 0.005 * y
    });
    std::fs::write(
        out.join("design.xml"),
        write_landxml(&[pad], START_NS / 1_000_000_000)?,
    )?;
    println!(
        "wrote site.mcap, cloud.ply, columns.ifc, design.xml to {}",
        out.display()
    );
    Ok(())
}
