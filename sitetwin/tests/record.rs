//! `sitetwin sim record` and `sim frame` as users run them: the bag is deterministic, decodes as the
//! ROS 2 types it claims, its clouds are the simulator's points, and bad input is a clear error.

mod common;
use common::sitetwin;
use sitetwin_formats::ros2::{BagReader, JointState, PointCloud2, Ros2Message, TFMessage};
use std::path::Path;
use std::process::Output;

type TestResult = Result<(), Box<dyn std::error::Error>>;

fn succeed(args: &[&str]) -> Output {
    let out = sitetwin(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{args:?}: {stderr}");
    out
}

fn record(scenario: &str, duration_s: &str, out: &Path) -> serde_json::Value {
    let dir = out.display().to_string();
    let args = ["sim", "record", "--scenario", scenario, "--seed", "3"];
    let out = succeed(
        &[
            &args[..],
            &["--duration-s", duration_s, "--out", &dir, "--json"],
        ]
        .concat(),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {stdout}"))
}

/// `sim frame` output read back with the formats crate's PLY reader.
fn reference_frame(source: &str, index: u64, dir: &Path) -> sitetwin_core::PointCloud {
    let ply = dir.join(format!("{source}-{index}.ply"));
    let (index, path) = (index.to_string(), ply.display().to_string());
    let args = ["sim", "frame", "--scenario", "loading", "--seed", "3"];
    succeed(
        &[
            &args[..],
            &["--source", source, "--index", &index, "--out", &path],
        ]
        .concat(),
    );
    match sitetwin_formats::read_cloud(&ply) {
        Ok(loaded) => loaded.cloud,
        Err(e) => panic!("{path}: {e}"),
    }
}

#[test]
fn a_loading_recording_is_deterministic_decodes_and_carries_the_simulators_points() -> TestResult {
    let dir = tempfile::tempdir()?;
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let summary = record("loading", "1.5", &a);
    record("loading", "1.5", &b);
    let bag = std::fs::read(a.join("loading.mcap"))?;
    assert!(
        bag == std::fs::read(b.join("loading.mcap"))?,
        "same seed, other bag bytes"
    );
    assert_eq!(summary["bag_bytes"].as_u64(), Some(bag.len() as u64));
    for file in [
        "site.toml",
        "truth/poses.parquet",
        "designs/truck_template.ply",
    ] {
        assert!(
            std::fs::read(a.join(file))? == std::fs::read(b.join(file))?,
            "{file}"
        );
    }

    let reader = BagReader::from_bytes(bag);
    assert_eq!(reader.profile()?, "ros2");
    let messages = reader.messages()?;
    let times: Vec<i64> = messages.iter().map(|m| m.log_time_ns).collect();
    assert!(
        times.windows(2).all(|w| w[0] <= w[1]),
        "log times out of order"
    );
    for type_name in [
        "sensor_msgs/msg/PointCloud2",
        "sensor_msgs/msg/Imu",
        "sensor_msgs/msg/NavSatFix",
        "geometry_msgs/msg/PoseStamped",
        "sensor_msgs/msg/JointState",
        "tf2_msgs/msg/TFMessage",
    ] {
        assert!(
            messages.iter().any(|m| m.type_name == type_name),
            "no {type_name}"
        );
    }
    let joints: JointState = messages
        .iter()
        .find(|m| m.topic == "/excavator1/joint_states")
        .ok_or("no joint states")?
        .decode()?;
    assert_eq!(joints.name, ["swing", "boom", "arm", "bucket"]);
    let tf: TFMessage = messages.first().ok_or("empty bag")?.decode()?;
    let children: Vec<&str> = tf
        .transforms
        .iter()
        .map(|t| t.child_frame_id.as_str())
        .collect();

    let clouds = |topic: &str| -> Vec<PointCloud2> {
        let on_topic = messages.iter().filter(|m| m.topic == topic);
        on_topic.filter_map(|m| m.decode().ok()).collect()
    };
    for (topic, source, index) in [
        ("/mast_pit1/points", "mast_pit1", 0),
        ("/excavator1/points", "excavator1", 3),
        ("/excavator1_arm/points", "excavator1-arm", 5),
    ] {
        let bag_clouds = clouds(topic);
        let cloud = bag_clouds
            .get(index)
            .ok_or(format!("{topic}: no cloud {index}"))?;
        assert!(
            children.contains(&cloud.header.frame_id.as_str()),
            "{topic} frame not in tf"
        );
        let points = cloud.to_xyzi()?;
        let reference = reference_frame(source, index as u64, dir.path());
        assert!(!reference.xyz.is_empty(), "{source} frame {index} is empty");
        assert_eq!(points.xyz, reference.xyz, "{topic} frame {index}");
        assert_eq!(
            points.intensity, reference.intensity,
            "{topic} frame {index}"
        );
        let t = points.time_offset_s.ok_or("no per-point t")?;
        assert!(
            t.iter().all(|t| (0.0..0.2).contains(t)),
            "{topic}: t outside the sweep"
        );
    }
    assert_eq!(
        clouds("/excavator1/points").len() as u64,
        summary["topics"]["/excavator1/points"]
            .as_u64()
            .unwrap_or(0)
    );

    let site: toml::Table = toml::from_str(&std::fs::read_to_string(a.join("site.toml"))?)?;
    assert_eq!(site["bag"].as_str(), Some("loading.mcap"));
    let sources = site["sources"].as_array().ok_or("no sources")?;
    let topics: Vec<&str> = sources.iter().filter_map(|s| s["topic"].as_str()).collect();
    assert!(
        topics.contains(&"/excavator1_arm/points") && topics.len() == 8,
        "{topics:?}"
    );
    assert_eq!(site["spheres"].as_array().map(Vec::len), Some(11));
    assert_eq!(summary["truth_rows"]["poses"].as_u64(), Some(15 + 6));
    assert_eq!(summary["truth_rows"]["extrinsics"].as_u64(), Some(8));
    Ok(())
}

#[test]
fn mcap_topics_match_the_cdr_types_they_carry() -> TestResult {
    let dir = tempfile::tempdir()?;
    record("grading", "0.3", dir.path());
    let reader = BagReader::open(&dir.path().join("grading.mcap"))?;
    for channel in reader.channels()? {
        assert_eq!(channel.message_encoding, "cdr", "{}", channel.topic);
        assert_eq!(channel.schema_encoding, "ros2msg", "{}", channel.topic);
    }
    let first_cloud = reader
        .messages()?
        .into_iter()
        .find(|m| m.topic == "/excavator1/points");
    let cloud: PointCloud2 = first_cloud.ok_or("no cloud")?.decode()?;
    assert_eq!(cloud.header.stamp_ns, sitetwin_sim::SIM_EPOCH_NS);
    assert_eq!(PointCloud2::TYPE_NAME, "sensor_msgs/msg/PointCloud2");
    let xml = std::fs::read_to_string(dir.path().join("designs/pad1.xml"))?;
    let tin = sitetwin_formats::landxml::read_landxml(&xml)?;
    assert_eq!(tin.len(), 1);
    Ok(())
}

#[test]
fn bad_scenario_source_index_or_directory_is_a_clear_error() -> TestResult {
    let dir = tempfile::tempdir()?;
    let ply = dir.path().join("f.ply").display().to_string();
    let file = dir.path().join("file");
    std::fs::write(&file, b"not a directory")?;
    let blocked = file.join("out").display().to_string();
    let frame = ["sim", "frame", "--scenario", "loading", "--out"];
    for (args, expected) in [
        (
            vec!["sim", "record", "--scenario", "quarry", "--out", &ply],
            "quarry",
        ),
        (
            vec!["sim", "record", "--scenario", "grading", "--out", &blocked],
            "out",
        ),
        (
            [&frame[..], &[&ply, "--source", "mast_x", "--index", "0"]].concat(),
            "mast_x",
        ),
        (
            [
                &frame[..],
                &[&ply, "--source", "mast_pit1", "--index", "999"],
            ]
            .concat(),
            "past the end",
        ),
        (
            [
                &frame[..],
                &[&blocked, "--source", "mast_pit1", "--index", "0"],
            ]
            .concat(),
            "out",
        ),
    ] {
        let out = sitetwin(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected) && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
    Ok(())
}
