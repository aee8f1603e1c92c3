//! Bags written by a real third-party writer, the Python `rosbags` package (installed by
//! `scripts/test` into `$HOME/.cache/sitetwin/venv`): layouts our own recorder never writes —
//! organised, padded, big-endian float64 clouds with NaNs; Ouster-style `uint32` nanosecond
//! times and `reflectivity`; Odometry poses; big-endian CDR; a rosbag2 folder — read back to the
//! values the writer put in (`tests/python/write_rosbags_bag.py` writes them to expected.json).

mod common;

use sitetwin_core::Iso3;
use sitetwin_edge_agent::source::{BagSource, InputStats, JointMap, Source, SourceFrame};
use sitetwin_edge_agent::{InputConfig, InputKind};
use std::path::Path;
use std::process::Command;
use std::sync::atomic::Ordering;

fn write_bag(dir: &Path) -> serde_json::Value {
    common::run_python_writer("write_rosbags_bag.py", dir, &[], "expected.json")
}

fn floats(v: &serde_json::Value) -> Vec<f32> {
    let list = v.as_array().expect("array");
    list.iter()
        .map(|x| x.as_f64().map_or(f32::NAN, |x| x as f32))
        .collect()
}

fn iso(v: &serde_json::Value) -> Iso3 {
    let xyz: Vec<f64> = v["xyz"]
        .as_array()
        .expect("xyz")
        .iter()
        .filter_map(|x| x.as_f64())
        .collect();
    let yaw = v["yaw_rad"].as_f64().expect("yaw");
    Iso3::new(
        nalgebra::Vector3::new(xyz[0], xyz[1], xyz[2]),
        nalgebra::Vector3::z() * yaw,
    )
}

fn same_or_both_nan(a: f32, b: f32) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

fn read(bag: &Path, topic: &str) -> (Vec<SourceFrame>, InputStats) {
    read_mapped(bag, topic, JointMap::default())
}

fn read_mapped(bag: &Path, topic: &str, joint_map: JointMap) -> (Vec<SourceFrame>, InputStats) {
    let input = InputConfig {
        joint_map,
        kind: InputKind::Bag,
        path: bag.to_path_buf(),
        points_topic: topic.into(),
        pose_topic: "/odom".into(),
        imu_topic: "/imu".into(),
        gnss_topic: "/gnss/fix".into(),
        joints_topic: "/joint_states".into(),
        base_frame_id: "base_link".into(),
        ..InputConfig::default()
    };
    let mut source = BagSource::open(&input).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(source.len_hint(), Some(10));
    source.collect_frames().unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn bags_written_by_rosbags_read_back_to_what_was_written() {
    let dir = tempfile::tempdir().expect("tempdir");
    let expected = write_bag(dir.path());
    let bag = dir.path().join("bag"); // the rosbag2 folder
    for topic in ["/velo/points", "/ouster/points"] {
        let (frames, stats) = read(&bag, topic);
        assert_eq!(stats.decode_errors.load(Ordering::Relaxed), 0, "{topic}");
        let want = expected[topic].as_array().expect("frames");
        assert_eq!(frames.len(), want.len(), "{topic}");
        for (got, want) in frames.iter().zip(want) {
            assert_eq!(Some(got.stamp_ns), want["stamp_ns"].as_i64(), "{topic}");
            assert_eq!(Some(got.frame_id.as_str()), want["frame_id"].as_str());
            let xyz = floats(&want["xyz"]);
            let flat: Vec<f32> = got.cloud.xyz.iter().flatten().copied().collect();
            assert_eq!(flat.len(), xyz.len(), "{topic}: points");
            assert!(
                flat.iter().zip(&xyz).all(|(a, b)| same_or_both_nan(*a, *b)),
                "{topic}: xyz"
            );
            let intensity = got
                .cloud
                .intensity
                .as_deref()
                .expect("intensity or reflectivity");
            assert_eq!(intensity, floats(&want["intensity"]).as_slice(), "{topic}");
            let t = got.time_offset_s.as_deref().expect("per-point time");
            let t_want = floats(&want["time_offset_s"]);
            assert!(
                t.iter().zip(&t_want).all(|(a, b)| (a - b).abs() < 1e-6),
                "{topic}: times"
            );
            // Odometry at 50 Hz has a sample at every 10 Hz stamp: the pose is the written one.
            let pose = got.site_from_machine.expect("pose");
            let d = pose.inverse() * iso(&want["site_from_machine"]);
            assert!(
                d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9,
                "{topic}"
            );
            let m = got.machine_from_sensor.inverse() * iso(&want["machine_from_sensor"]);
            assert!(
                m.translation.vector.norm() < 1e-9 && m.rotation.angle() < 1e-9,
                "{topic}"
            );
            // Joint names arrive in alternating order; they are matched by name.
            for (name, angle) in &got.joints {
                let w = want["joints"][name].as_f64().expect("joint");
                assert!((angle - w).abs() < 1e-9, "{topic}: {name} {angle} vs {w}");
            }
            assert_eq!(got.joints.len(), 4);
        }
        // 100 Hz IMU in big-endian CDR, 10 Hz GNSS: batched between frames.
        let imu: usize = frames.iter().skip(1).map(|f| f.imu.len()).sum();
        let gnss: usize = frames.iter().skip(1).map(|f| f.gnss.len()).sum();
        assert_eq!((imu, gnss), (90, 9), "{topic}");
        assert!((frames[1].imu[0].gyro_rad_s[2] - 0.1).abs() < 1e-12);
        assert!((frames[1].gnss[0].sigma_m[0] - 0.02).abs() < 1e-9);
    }
}

#[test]
fn replay_runs_a_rosbags_bag_through_the_pipeline() {
    let dir = tempfile::tempdir().expect("tempdir");
    let expected = write_bag(dir.path());
    let out = Command::new(env!("CARGO_BIN_EXE_sitetwin"))
        .env("SITETWIN_LISTEN", "tcp/127.0.0.1:0")
        .arg("replay")
        .arg(dir.path().join("bag"))
        .arg("--site")
        .arg(dir.path().join("site.toml"))
        .arg("--out")
        .arg(dir.path().join("archive"))
        .arg("--json")
        .output()
        .expect("run sitetwin");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("JSON");
    assert_eq!(summary["frames"], 20, "{summary}");
    assert_eq!(summary["hub_frames"], 20, "{summary}");
    assert_eq!(summary["input_errors"], 0, "{summary}");
    assert_eq!(summary["frames_without_pose"], 0, "{summary}");
    // Every finite point within the default 0.5–120 m range reaches the wire.
    let finite: usize = ["/velo/points", "/ouster/points"]
        .iter()
        .flat_map(|t| expected[*t].as_array().expect("frames"))
        .map(|f| {
            let xyz = floats(&f["xyz"]);
            xyz.chunks(3)
                .filter(|p| {
                    let r = p.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>().sqrt();
                    r.is_finite() && (0.5..=120.0).contains(&r)
                })
                .count()
        })
        .sum();
    assert_eq!(summary["points"].as_u64(), Some(finite as u64), "{summary}");
}

/// `sitetwin replay <bag> --site <site> --out <bag>/archive --json`: the summary and stderr.
fn replay(bag: &Path, site: &Path) -> (serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sitetwin"))
        .env("SITETWIN_LISTEN", "tcp/127.0.0.1:0")
        .arg("replay")
        .arg(bag)
        .arg("--site")
        .arg(site)
        .arg("--out")
        .arg(bag.join("archive"))
        .arg("--json")
        .output()
        .expect("run sitetwin");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary = serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("JSON");
    (summary, stderr)
}

/// Where each cloud's bytes end in the (uncompressed) bag file, from the intact bag.
fn cloud_ends(mcap: &[u8]) -> Vec<usize> {
    let reader = sitetwin_formats::ros2::BagReader::from_bytes(mcap.to_vec());
    let messages = reader.messages().expect("intact bag");
    messages
        .iter()
        .filter(|m| m.topic.ends_with("/points"))
        .map(|m| {
            let at = mcap
                .windows(m.data.len())
                .position(|w| w == m.data.as_slice())
                .expect("rosbags writes uncompressed chunks: the cloud is in the file as is");
            at + m.data.len()
        })
        .collect()
}

#[test]
fn a_rosbags_bag_cut_short_replays_every_frame_before_the_cut_and_reports_the_loss() {
    // What an excavator's recorder leaves when its power is cut: the data section up to the
    // last write, no summary, no footer; and a rosbag2 folder without its metadata.yaml.
    let dir = tempfile::tempdir().expect("tempdir");
    common::run_python_writer(
        "write_rosbags_bag.py",
        dir.path(),
        &["150".into()],
        "expected.json",
    );
    let mcap = std::fs::read(dir.path().join("bag/bag.mcap")).expect("bag");
    let ends = cloud_ends(&mcap);
    assert_eq!(ends.len(), 300);
    for share in [0.35, 0.8] {
        let cut = (mcap.len() as f64 * share) as usize;
        let folder = dir.path().join(format!("cut{share}"));
        std::fs::create_dir(&folder).expect("mkdir");
        std::fs::write(folder.join("bag.mcap"), &mcap[..cut]).expect("cut");
        let (summary, stderr) = replay(&folder, &dir.path().join("site.toml"));
        let before = ends.iter().filter(|&&e| e <= cut).count();
        assert!(before > 0 && before < 300, "{before}");
        assert_eq!(summary["frames"], before as u64, "cut at {cut}: {summary}");
        assert_eq!(summary["hub_frames"], before as u64, "{summary}");
        assert_eq!(summary["input_errors"], 0, "{summary}");
        // Each source (two LiDARs in the one bag) says what its file lost.
        for source in summary["sources"].as_array().expect("sources") {
            let loss = &source["input_loss"];
            assert_eq!(loss["damaged_regions"], 1, "{loss}");
            assert_eq!(loss["messages_counted"], false, "{loss}");
            let lost = loss["bytes_lost"].as_u64().expect("bytes");
            assert!(lost > 0 && lost < 2 << 20, "{loss}");
        }
        // `sitetwin inspect` sees the same: the clouds before the cut, the file not closed.
        let out = Command::new(env!("CARGO_BIN_EXE_sitetwin"))
            .arg("inspect")
            .arg(&folder)
            .arg("--json")
            .output()
            .expect("run sitetwin inspect");
        let inspection: serde_json::Value =
            serde_json::from_slice(&out.stdout).expect("inspect JSON");
        assert_eq!(inspection["metadata_yaml"], false, "{inspection}");
        let file = &inspection["files"][0];
        assert_eq!(file["closed"], false, "{file}");
        assert_eq!(file["damage"].as_array().map(Vec::len), Some(1), "{file}");
        let clouds: u64 = file["topics"]
            .as_array()
            .expect("topics")
            .iter()
            .filter(|t| t["topic"].as_str().is_some_and(|t| t.ends_with("/points")))
            .filter_map(|t| t["messages"].as_u64())
            .sum();
        assert_eq!(clouds, before as u64, "{file}");
        // Said once per source at WARN, naming the file.
        let warnings = stderr
            .matches("damaged bag, read as far as it goes")
            .count();
        assert_eq!(warnings, 2, "{stderr}");
    }

    // rosbags writes no chunk CRC (0: "not computed"), so a flipped byte in a message's data is
    // beyond any reader; a damaged record inside a chunk is not. A chunk's first record gets an
    // impossible length: the first chunk with clouds is dropped, the chunks around it replay, and the loss is
    // counted from the summary.
    let summary = mcap::Summary::read(&mcap)
        .expect("summary")
        .expect("has one");
    let chunk = summary
        .chunk_indexes
        .iter()
        .find(|c| {
            let range = c.chunk_start_offset..=c.chunk_start_offset + c.chunk_length;
            ends.iter().any(|&e| range.contains(&(e as u64)))
        })
        .expect("a chunk with clouds");
    let records_at = chunk.chunk_start_offset as usize + 9 + 8 + 8 + 8 + 4 + 4 + 8;
    let mut flipped = mcap.clone();
    flipped[records_at + 1 + 6] = 0x7f;
    let folder = dir.path().join("flipped");
    std::fs::create_dir(&folder).expect("mkdir");
    std::fs::write(folder.join("bag.mcap"), &flipped).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_sitetwin"))
        .args(["inspect", "--json"])
        .arg(folder.join("bag.mcap"))
        .output()
        .expect("run sitetwin inspect");
    let inspection: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let damage = &inspection["damage"][0];
    assert!(
        damage["what"]
            .as_str()
            .is_some_and(|w| w.contains("chunk dropped")),
        "{inspection}"
    );
    assert_eq!(
        damage["offset"].as_u64(),
        Some(chunk.chunk_start_offset),
        "{inspection}"
    );
    let (start, len) = (
        damage["offset"].as_u64().expect("offset"),
        damage["bytes"].as_u64().expect("bytes"),
    );
    let lost = ends
        .iter()
        .filter(|&&e| (start..=start + len).contains(&(e as u64)))
        .count();
    assert!(lost > 0, "{inspection}");
    assert_eq!(inspection["messages_lost_counted"], true, "{inspection}");
    let (summary, _) = replay(&folder, &dir.path().join("site.toml"));
    assert_eq!(summary["frames"], (300 - lost) as u64, "{summary}");
    assert_eq!(summary["input_loss"]["damaged_regions"], 2, "{summary}");
    assert_eq!(summary["input_loss"]["messages_counted"], true, "{summary}");
}

#[test]
fn a_driver_s_joint_names_read_through_the_site_file_s_joint_map() {
    // Regression: JointState names of a driver's own (ex1_boom_joint, ..., another order, one extra
    // joint) gave no joint readings and no error, so the self-filter silently did nothing.
    let dir = tempfile::tempdir().expect("tempdir");
    let expected = common::run_python_writer(
        "write_rosbags_bag.py",
        dir.path(),
        &["10".into(), "--driver-joint-names".into()],
        "expected.json",
    );
    let bag = dir.path().join("bag");
    let topic = "/velo/points";

    // Without a map: every JointState is an error, counted; no frame has joints.
    let (frames, stats) = read(&bag, topic);
    let errors = stats.decode_errors.load(Ordering::Relaxed);
    assert!(errors >= 50, "{errors} JointState errors counted"); // 50 Hz over 1 s
    assert!(frames.iter().all(|f| f.joints.is_empty()));

    // With the map the site file carries, each frame has the four joints the driver wrote.
    let site: toml::Value =
        toml::from_str(&std::fs::read_to_string(dir.path().join("site.toml")).expect("site.toml"))
            .expect("site.toml parses");
    let map: JointMap = site["machines"][0]["joint_map"]
        .clone()
        .try_into()
        .expect("joint_map");
    assert_eq!(map.boom, "ex1_boom_joint");
    let (frames, stats) = read_mapped(&bag, topic, map);
    assert_eq!(stats.decode_errors.load(Ordering::Relaxed), 0);
    let want = expected[topic].as_array().expect("frames");
    assert_eq!(frames.len(), want.len());
    for (got, want) in frames.iter().zip(want) {
        let names: Vec<&str> = got.joints.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["swing", "boom", "arm", "bucket"]);
        for (name, angle) in &got.joints {
            let w = want["joints"][name].as_f64().expect("joint");
            assert!((angle - w).abs() < 1e-9, "{name} {angle} vs {w}");
        }
    }
}
