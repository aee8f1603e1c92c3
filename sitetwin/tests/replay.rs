//! `sitetwin replay` and the bag source on the simulator's own recordings: every frame comes back
//! with the simulator's points, per-point times, stamps, true pose and mount, and the CLI pushes
//! every frame through edge, hub and analytics. Bad input is a clear error.

mod common;
use common::sitetwin;
use sitetwin_edge_agent::source::{BagSource, InputStats, Source, SourceFrame};
use sitetwin_edge_agent::{InputConfig, InputKind};
use sitetwin_sim::site::SiteSim;
use std::path::Path;

const SEED: &str = "3";
const DURATION_S: &str = "3";

fn record_loading(dir: &Path) {
    let out = dir.display().to_string();
    let args = ["sim", "record", "--scenario", "loading", "--seed", SEED];
    let done = sitetwin(&[&args[..], &["--duration-s", DURATION_S, "--out", &out]].concat());
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
}

fn bag_frames(input: &InputConfig) -> (Vec<SourceFrame>, InputStats) {
    let mut source = BagSource::open(input).unwrap_or_else(|e| panic!("open: {e}"));
    source
        .collect_frames()
        .unwrap_or_else(|e| panic!("produce: {e}"))
}

fn max_abs(a: &sitetwin_core::Iso3, b: &sitetwin_core::Iso3) -> (f64, f64) {
    let d = a.inverse() * b;
    (d.translation.vector.norm(), d.rotation.angle())
}

#[test]
fn the_bag_source_returns_the_simulators_frames() {
    let dir = tempfile::tempdir().expect("tempdir");
    record_loading(dir.path());
    let bag = dir.path().join("loading.mcap");
    let seed: u64 = SEED.parse().expect("seed");
    // Cab LiDAR (pose topic, mount from /tf_static), arm profilometer (mount through the joints'
    // forward kinematics), a mast (pose from the static site ← mast chain).
    let cases = [
        (
            "excavator1",
            "/excavator1/points",
            "excavator1/base_link",
            "",
        ),
        (
            "excavator1-arm",
            "/excavator1_arm/points",
            "excavator1/base_link",
            "excavator1/arm_link",
        ),
        ("mast_pit1", "/mast_pit1/points", "mast_pit1/base_link", ""),
    ];
    for (source, topic, base, arm) in cases {
        let machine = !source.starts_with("mast");
        let input = InputConfig {
            kind: InputKind::Bag,
            path: bag.clone(),
            points_topic: topic.into(),
            pose_topic: if machine {
                "/excavator1/pose".into()
            } else {
                String::new()
            },
            joints_topic: if machine {
                "/excavator1/joint_states".into()
            } else {
                String::new()
            },
            imu_topic: if machine {
                "/excavator1/imu".into()
            } else {
                String::new()
            },
            gnss_topic: if machine {
                "/excavator1/gnss/fix".into()
            } else {
                String::new()
            },
            base_frame_id: base.into(),
            arm_frame_id: arm.into(),
            arm_model: if arm.is_empty() {
                String::new()
            } else {
                "zx200".into()
            },
            ..InputConfig::default()
        };
        let (frames, stats) = bag_frames(&input);
        let mut sim = SiteSim::named("loading", seed, Some(3.0))
            .and_then(|s| s.only(&[source]))
            .expect("sim");
        let truth: Vec<_> = std::iter::from_fn(|| sim.next_frame()).collect();
        assert_eq!(frames.len(), truth.len(), "{source}: frame count");
        assert!(!frames.is_empty(), "{source}: no frames");
        assert_eq!(
            stats
                .decode_errors
                .load(std::sync::atomic::Ordering::Relaxed),
            0
        );
        let (mut worst_mount_m, mut worst_pose_m) = (0.0f64, 0.0f64);
        for (got, want) in frames.iter().zip(&truth) {
            assert_eq!(got.stamp_ns, want.stamp_ns, "{source}");
            assert_eq!(got.cloud.xyz, want.cloud.xyz, "{source}: points");
            assert_eq!(got.time_offset_s.as_deref(), Some(&want.time_offset_s[..]));
            let pose = got.site_from_machine.expect("pose at every frame");
            let (dt, dr) = max_abs(&pose, &want.site_from_machine);
            // Past the last 10 Hz pose (2.9 s) the track holds it: error up to speed × 60 ms.
            let held = got.stamp_ns - frames[0].stamp_ns > 2_900_000_000;
            worst_pose_m = worst_pose_m.max(if held { 0.0 } else { dt });
            assert!(dt < 0.1, "{source}: held pose off by {dt} m");
            assert!(dr < 1e-3, "{source}: pose rotation off by {dr} rad");
            // The mount as the machine knows it: the nominal extrinsic; on the arm, through the
            // joint encoders (the bag's readings, σ = joint noise, interpolated to the stamp).
            let (mt, _) = max_abs(&got.machine_from_sensor, &want.machine_from_sensor_nominal);
            worst_mount_m = worst_mount_m.max(mt);
            if machine {
                assert_eq!(got.joints.len(), 4, "{source}: joints");
            }
        }
        // Poses are float64 in the bag. The cab's frames carry a pose sample at their stamp
        // (exact); the arm's 25 Hz frames fall between the 10 Hz poses and get interpolated ones
        // (the base drives ≤ 1.5 m/s over uneven ground: ≤ 1 mm, 1e-3 rad). Fixed mounts are
        // exact; the arm's mount differs by two independent joint-noise draws through ≤ 6 m of
        // lever arm.
        assert!(
            worst_pose_m < 1e-3,
            "{source}: pose off by {worst_pose_m} m"
        );
        // Every IMU sample after the first frame lands in exactly one frame's batch.
        if machine {
            let batched: usize = frames.iter().skip(1).map(|f| f.imu.len()).sum();
            let span_s = (frames[frames.len() - 1].stamp_ns - frames[0].stamp_ns) as f64 * 1e-9;
            // 200 Hz, recorded up to the last cab frame (2.9 s).
            let expected = span_s.min(2.9) * 200.0;
            assert!(
                (batched as f64 - expected).abs() <= 2.0,
                "{source}: {batched} IMU samples in {span_s} s"
            );
        }
        let mount_tol_m = if arm.is_empty() { 1e-6 } else { 0.03 };
        assert!(
            worst_mount_m < mount_tol_m,
            "{source}: mount off by {worst_mount_m} m"
        );
        eprintln!(
            "{source}: {} frames, worst mount {worst_mount_m:.2e} m",
            frames.len()
        );
    }
}

#[test]
fn replay_pushes_every_recorded_frame_through_the_pipeline() {
    let dir = tempfile::tempdir().expect("tempdir");
    record_loading(dir.path());
    let (bag, site, out) = (
        dir.path().join("loading.mcap"),
        dir.path().join("site.toml"),
        dir.path().join("archive"),
    );
    let args = [
        "replay",
        &bag.display().to_string(),
        "--site",
        &site.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--json",
    ]
    .map(String::from);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let done = sitetwin(&args);
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&done.stdout);
    let summary: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("JSON summary");
    let counts = sitetwin_formats::ros2::BagReader::open(&bag)
        .and_then(|r| r.message_counts())
        .expect("bag counts");
    let sources = summary["sources"].as_array().expect("sources");
    assert_eq!(sources.len(), 8, "{summary}");
    for s in sources {
        let name = s["source"].as_str().expect("name");
        let topic = format!("/{}/points", name.replace('-', "_"));
        assert_eq!(s["frames"].as_u64(), counts.get(&topic).copied(), "{name}");
        assert_eq!(s["input_errors"], 0, "{name}");
        assert_eq!(s["frames_without_pose"], 0, "{name}");
    }
    assert_eq!(summary["hub_frames"], summary["frames"], "{summary}");
    assert_eq!(summary["decode_errors"], 0);
    assert!(
        summary["self_filtered_points"].as_u64() > Some(0),
        "{summary}"
    );
    assert!(summary["rows_written"].as_u64() > Some(0), "{summary}");
    // The site file lists the surveyed spheres, so the hub registers the recording's masts from them and
    // the summary says how each came out (no truth in a recording: its error fields are null).
    let registrations = summary["registration"].as_array().expect("registration");
    let masts = sources
        .iter()
        .filter(|s| s["source"].as_str().is_some_and(|n| n.starts_with("mast")))
        .count();
    assert_eq!(registrations.len(), masts, "{summary}");
    for r in registrations {
        assert_eq!(r["method"], "spheres", "{r}");
        assert!(
            r["error_vs_truth_m"].is_null() || r["registered"] == false,
            "{r}"
        );
    }
}

#[test]
fn replay_refuses_bad_input_with_a_clear_message() {
    let dir = tempfile::tempdir().expect("tempdir");
    let site = dir.path().join("wrong-topic.toml");
    std::fs::write(
        &site,
        "[[sources]]\nsource = \"lidar\"\ntopic = \"/nope\"\n",
    )
    .expect("write");
    // Every run writes into the temporary directory, never the crate's own.
    let out = dir.path().join("archive").display().to_string();
    let missing = sitetwin(&[
        "replay",
        "/no/such.mcap",
        "--site",
        &site.display().to_string(),
        "--out",
        &out,
    ]);
    assert!(!missing.status.success());
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(stderr.contains("/no/such.mcap"), "{stderr}");

    record_loading(dir.path());
    let bag = dir.path().join("loading.mcap").display().to_string();
    let site = site.display().to_string();
    let wrong = sitetwin(&["replay", &bag, "--site", &site, "--out", &out]);
    assert!(!wrong.status.success());
    let stderr = String::from_utf8_lossy(&wrong.stderr);
    assert!(
        stderr.contains("no topic \"/nope\"") && stderr.contains("/excavator1/points"),
        "{stderr}"
    );
}

/// Replays `dir`'s grading recording with `site` as its site file; the summary.
fn replay_grading(dir: &Path, site: &Path) -> serde_json::Value {
    let path = |p: &Path| p.display().to_string();
    let stem = site
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (bag, out) = (
        dir.join("grading.mcap"),
        dir.join(format!("archive-{stem}")),
    );
    let done = sitetwin(&[
        "replay",
        &path(&bag),
        "--site",
        &path(site),
        "--out",
        &path(&out),
        "--json",
    ]);
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let stdout = String::from_utf8_lossy(&done.stdout);
    serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("JSON summary")
}

#[test]
fn a_machine_that_is_no_preset_filters_by_the_site_file_s_dh_table() {
    // The recording's excavator renamed to a model no preset has: the self-filter comes from the DH keys
    // and link radii `sim record` writes, and removes exactly the points the preset removed. Without the
    // radii the machine has no description: it gets no self-filter (warned) and nothing is removed.
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().display().to_string();
    let done = sitetwin(&[
        "sim",
        "record",
        "--scenario",
        "grading",
        "--seed",
        SEED,
        "--duration-s",
        "2",
        "--out",
        &out,
    ]);
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let preset = replay_grading(dir.path(), &dir.path().join("site.toml"));
    let text = std::fs::read_to_string(dir.path().join("site.toml")).expect("site.toml");
    let model_line = text
        .lines()
        .find(|l| l.starts_with("model = "))
        .expect("a model line")
        .to_string();
    let custom = dir.path().join("custom.toml");
    std::fs::write(&custom, text.replace(&model_line, "model = \"ex_custom\"")).expect("write");
    let dh = replay_grading(dir.path(), &custom);
    let removed = |s: &serde_json::Value| s["self_filtered_points"].as_u64().unwrap_or(0);
    assert!(removed(&preset) > 1000, "{preset}");
    assert_eq!(removed(&dh), removed(&preset), "{dh}");
    assert_eq!(dh["self_filter_unposed_frames"], 0, "{dh}");
    let bare = dir.path().join("bare.toml");
    let mut no_radii: toml::Value =
        toml::from_str(&std::fs::read_to_string(&custom).expect("custom.toml")).expect("parses");
    if let Some(m) = no_radii["machines"][0].as_table_mut() {
        m.remove("link_radius_m");
    }
    let no_radii = toml::to_string(&no_radii).expect("serialises");
    std::fs::write(&bare, no_radii).expect("write");
    assert_eq!(removed(&replay_grading(dir.path(), &bare)), 0);
}
