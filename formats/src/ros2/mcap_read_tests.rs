//! Bags written by [`BagWriter`] read back by [`BagReader`].

use super::*;
use crate::ros2::*;
use std::io::Cursor;

fn tf_static() -> TFMessage {
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header::new(1_000, "base_link"),
            child_frame_id: "lidar_front".into(),
            transform: Transform {
                translation: Vector3 {
                    x: 0.5,
                    y: 0.0,
                    z: 2.0,
                },
                rotation: Quaternion::IDENTITY,
            },
        }],
    }
}

fn joints(stamp_ns: i64) -> JointState {
    JointState {
        header: Header::new(stamp_ns, ""),
        name: ["swing", "boom", "arm", "bucket"]
            .map(String::from)
            .to_vec(),
        position: vec![0.1, -0.5, 1.2, 0.3],
        ..JointState::default()
    }
}

#[test]
fn a_bag_with_every_type_reads_back_the_same_messages() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("site.mcap");
    let xyz = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
    let cloud = PointCloud2::from_xyzi(
        Header::new(2_000, "lidar_front"),
        &xyz,
        Some(&[1.0, 2.0]),
        None,
    )
    .expect("cloud");
    let imu = Imu {
        header: Header::new(3_000, "imu"),
        orientation: Quaternion::IDENTITY,
        ..Imu::default()
    };
    let fix = NavSatFix {
        header: Header::new(4_000, "gnss"),
        latitude: 47.4,
        longitude: 8.5,
        ..NavSatFix::default()
    };
    let pose = PoseStamped {
        header: Header::new(5_000, "site"),
        ..PoseStamped::default()
    };
    let mut bag = BagWriter::create(&path).expect("create");
    bag.write("/tf_static", 1_000, &tf_static()).expect("tf");
    bag.write("/lidar/points", 2_000, &cloud).expect("cloud");
    bag.write("/imu", 3_000, &imu).expect("imu");
    bag.write("/gnss/fix", 4_000, &fix).expect("fix");
    bag.write("/machine/pose", 5_000, &pose).expect("pose");
    bag.write("/joint_states", 6_000, &joints(6_000))
        .expect("joints");
    bag.write("/joint_states", 7_000, &joints(7_000))
        .expect("joints");
    bag.finish().expect("finish");

    let bag = BagReader::open(&path).expect("open");
    assert_eq!(bag.profile().expect("profile"), "ros2");
    let messages = bag.messages().expect("messages");
    let topics: Vec<_> = messages
        .iter()
        .map(|m| (m.topic.as_str(), m.log_time_ns))
        .collect();
    assert_eq!(topics.len(), 7);
    assert_eq!(topics[0], ("/tf_static", 1_000));
    assert_eq!(messages[0].decode::<TFMessage>().expect("tf"), tf_static());
    assert_eq!(messages[1].decode::<PointCloud2>().expect("cloud"), cloud);
    assert_eq!(messages[2].decode::<Imu>().expect("imu"), imu);
    assert_eq!(messages[3].decode::<NavSatFix>().expect("fix"), fix);
    assert_eq!(messages[4].decode::<PoseStamped>().expect("pose"), pose);
    assert_eq!(
        messages[6].decode::<JointState>().expect("joints"),
        joints(7_000)
    );
    assert!(matches!(
        messages[6].decode::<Imu>(),
        Err(BagError::TypeMismatch { .. })
    ));

    let channels = bag.channels().expect("channels");
    assert_eq!(channels.len(), 6);
    assert!(channels
        .iter()
        .all(|c| c.schema_encoding == "ros2msg" && c.message_encoding == "cdr"));
    let tf = channels
        .iter()
        .find(|c| c.topic == "/tf_static")
        .expect("tf channel");
    assert_eq!(tf.type_name, "tf2_msgs/msg/TFMessage");
    assert_eq!(tf.schema_text, TFMessage::DEFINITION);
    assert!(tf.metadata["offered_qos_profiles"].contains("durability: 1\n"));
    let imu_channel = channels
        .iter()
        .find(|c| c.topic == "/imu")
        .expect("imu channel");
    assert!(imu_channel.metadata["offered_qos_profiles"].contains("durability: 2\n"));
}

#[test]
fn a_bag_on_disk_is_streamed_per_pass_not_held_in_memory() {
    // A day's bag is gigabytes and a replay opens it once per source: opening must not copy it.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("day.mcap");
    let mut bag = BagWriter::create(&path).expect("create");
    for i in 0..200 {
        bag.write("/joint_states", 1_000 + i, &joints(1_000 + i))
            .expect("joints");
    }
    bag.finish().expect("finish");
    let reader = BagReader::open(&path).expect("open");
    let mut seen = 0;
    reader
        .for_each(
            |_| true,
            |_| {
                seen += 1;
                ControlFlow::Continue(())
            },
        )
        .expect("first pass");
    assert_eq!(seen, 200);
    assert_eq!(
        reader.message_counts().expect("counts")["/joint_states"],
        200
    );
    // Each pass reads the file again: once it is gone, the next pass says so.
    std::fs::remove_file(&path).expect("remove");
    assert!(matches!(
        reader.messages(),
        Err(BagError::Io { path: p, .. }) if p == path
    ));
}

#[test]
fn writer_refuses_what_a_bag_cannot_hold() {
    let mut bag = BagWriter::new(Cursor::new(Vec::new())).expect("bag");
    assert!(matches!(
        bag.write("/j", -1, &joints(0)),
        Err(BagError::NegativeTime { .. })
    ));
    bag.write("/j", 0, &joints(0)).expect("first");
    assert!(matches!(
        bag.write("/j", 1, &tf_static()),
        Err(BagError::TypeMismatch { .. })
    ));
    let best_effort = Qos {
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
    };
    assert!(matches!(
        bag.set_qos("/j", best_effort),
        Err(BagError::QosAfterFirstWrite { .. })
    ));
    bag.set_qos("/points", best_effort)
        .expect("before first write");
    bag.write("/points", 2, &PointCloud2::default())
        .expect("points");
    let bytes = bag.finish().expect("finish").into_inner();
    let reader = BagReader::from_bytes(bytes);
    let channels = reader.channels().expect("channels");
    assert!(channels[1].metadata["offered_qos_profiles"].contains("reliability: 2\n"));
    assert_eq!(reader.messages().expect("messages").len(), 2);
    assert!(BagReader::from_bytes(b"not an mcap".to_vec())
        .messages()
        .is_err());
}
