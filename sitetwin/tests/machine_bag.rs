//! A machine no preset describes, replayed with its URDF and its driver's joint names (#9's "Done
//! when"): `tests/python/write_machine_bag.py` writes the URDF (xml.etree), a rosbags bag whose every
//! return is labelled arm or ground by its own ray casting, and the site file (`urdf`, `joint_map`).
//! `sitetwin replay` runs it at half real time while this test joins the site over Zenoh and reads every
//! cloud the edge put on the wire: ≥ 99.5 % of the arm's returns are gone and ≥ 99 % of the ground's
//! stay, the bucket down to 10 cm over the ground. Two controls show the test can fail: the same bag
//! with a preset's shape (`model = "pc138us"`), and with no joint map (refused by name).

mod common;

use serde_json::Value;
use sitetwin_bus::{Bus, ZenohConfig};
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::CloudFrame;
use sitetwin_proto::WireMessage;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Intensity above this: a return the writer put on the arm (200); below: the ground (20).
const ARM_ABOVE: f32 = 110.0;

/// What one replay put on the wire: per frame stamp, (arm, ground) returns; and its summary.
struct Wire {
    frames: BTreeMap<i64, (u64, u64)>,
    summary: Value,
    stderr: String,
}

/// Replays `dir/bag` with `site` at half real time (a subscriber joining late misses little), reading the edge's clouds over Zenoh as they go out.
fn replay_on_the_wire(dir: &Path, site: &Path) -> Wire {
    let port = sitetwin_tests::free_port().expect("free port");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let child = Command::new(common::sitetwin_bin())
        .arg("replay")
        .arg(dir.join("bag"))
        .arg("--site")
        .arg(site)
        .arg("--out")
        .arg(dir.join(format!("archive-{port}")))
        .args(["--speed", "0.5", "--listen", &endpoint, "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run sitetwin replay");
    let done = std::thread::spawn(move || child.wait_with_output().expect("replay output"));
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    let frames = runtime.block_on(async {
        let started = Instant::now();
        let bus = loop {
            match Bus::open(&ZenohConfig::client_of(&endpoint)).await {
                Ok(bus) => break bus,
                Err(e) if started.elapsed() > Duration::from_secs(30) => {
                    panic!("cannot join the replay at {endpoint}: {e}")
                }
                Err(_) => tokio::time::sleep(Duration::from_millis(50)).await,
            }
        };
        let key = keys::edge("replay", "ex1", EdgeTopic::Cloud).expect("key");
        let clouds = bus.subscribe(&key).await.expect("subscribe");
        let mut frames = BTreeMap::new();
        let mut quiet_since = None;
        loop {
            match tokio::time::timeout(Duration::from_millis(200), clouds.recv_async()).await {
                Ok(Ok(sample)) => {
                    quiet_since = None;
                    let frame = CloudFrame::decode(&sample.payload().to_bytes()).expect("frame");
                    let cloud = frame.points().expect("points");
                    let intensity = cloud.intensity.expect("intensity on the wire");
                    let arm = intensity.iter().filter(|i| **i > ARM_ABOVE).count() as u64;
                    frames.insert(frame.stamp_ns, (arm, intensity.len() as u64 - arm));
                }
                Ok(Err(_)) => break,
                Err(_) if done.is_finished() => {
                    // The replay has ended: anything still in flight arrives within a second.
                    let since = *quiet_since.get_or_insert_with(Instant::now);
                    if since.elapsed() > Duration::from_secs(1) {
                        break;
                    }
                }
                Err(_) if started.elapsed() > Duration::from_secs(120) => break,
                Err(_) => {}
            }
        }
        let _ = bus.close().await;
        frames
    });
    let out = done.join().expect("replay thread");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary = serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("JSON");
    Wire {
        frames,
        summary,
        stderr,
    }
}

/// (share of arm returns removed, share of ground returns kept) over the frames that reached the
/// subscriber, against the writer's labels.
fn figures(wire: &Wire, expected: &Value) -> (f64, f64, usize) {
    let (mut arm_in, mut arm_left, mut ground_in, mut ground_left, mut n) = (0, 0, 0, 0, 0);
    for f in expected["frames"].as_array().expect("frames") {
        let stamp = f["stamp_ns"].as_i64().expect("stamp");
        let Some(&(arm, ground)) = wire.frames.get(&stamp) else {
            continue;
        };
        n += 1;
        arm_in += f["arm"].as_u64().expect("arm");
        ground_in += f["ground"].as_u64().expect("ground");
        arm_left += arm;
        ground_left += ground;
    }
    (
        1.0 - arm_left as f64 / arm_in.max(1) as f64,
        ground_left as f64 / ground_in.max(1) as f64,
        n,
    )
}

#[test]
fn a_machine_unlike_the_presets_filters_by_its_urdf_and_joint_map() {
    let dir = tempfile::tempdir().expect("tempdir");
    let expected =
        common::run_python_writer("write_machine_bag.py", dir.path(), &[], "expected.json");
    let site = dir.path().join("site.toml");
    let wire = replay_on_the_wire(dir.path(), &site);
    let (arm_removed, ground_kept, frames) = figures(&wire, &expected);
    eprintln!(
        "URDF + joint map: {frames} frames on the wire, arm removed {arm_removed:.4}, ground kept {ground_kept:.4} (bucket tip down to {:.3} m)",
        expected["min_tip_height_m"]
    );
    assert!(
        frames >= 20,
        "{frames} of 30 frames reached the subscriber\n{}",
        wire.stderr
    );
    assert_eq!(wire.summary["input_errors"], 0, "{}", wire.summary);
    assert_eq!(
        wire.summary["self_filter_unposed_frames"], 0,
        "{}",
        wire.summary
    );
    assert!(arm_removed >= 0.995, "arm removed {arm_removed}");
    assert!(ground_kept >= 0.99, "ground kept {ground_kept}");

    // Controls. The preset's shape (its chain and cylinders on this machine's joint angles) misses
    // the offset boom and reaches elsewhere.
    let text = std::fs::read_to_string(&site).expect("site.toml");
    let preset = dir.path().join("preset.toml");
    std::fs::write(
        &preset,
        text.replace("urdf = \"ex1.urdf\"", "model = \"pc138us\""),
    )
    .expect("write");
    let wire = replay_on_the_wire(dir.path(), &preset);
    let (arm_p, ground_p, _) = figures(&wire, &expected);
    eprintln!("the preset pc138us instead: arm removed {arm_p:.4}, ground kept {ground_p:.4}");
    assert!(
        arm_p < 0.995 || ground_p < 0.99,
        "the wrong shape met the goals too: {arm_p} {ground_p}"
    );
    // Without the joint map the URDF's joints match no configured name: refused, naming them.
    let bare = dir.path().join("bare.toml");
    let joint_map = text
        .lines()
        .find(|l| l.starts_with("joint_map"))
        .expect("a joint_map line");
    std::fs::write(&bare, text.replace(joint_map, "")).expect("write");
    let (bag, bare) = (
        dir.path().join("bag").display().to_string(),
        bare.display().to_string(),
    );
    let out = common::sitetwin(&["replay", &bag, "--site", &bare, "--out", &bag]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "replayed a URDF with unmapped joints"
    );
    assert!(
        stderr.contains("ex1_boom_joint") && stderr.contains("not mapped"),
        "{stderr}"
    );
}
