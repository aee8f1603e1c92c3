//! The CLI as users run it: exit codes, JSON output contracts, and errors on bad input.

mod common;
use common::sitetwin;
use std::path::{Path, PathBuf};
use std::process::Output;

/// `tests/data/real/<file>` of the repository; panics naming the file and the folder when it is missing.
fn real(file: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/real")
        .join(file);
    assert!(
        path.exists(),
        "real test file {} is missing: it ships in tests/data/real (see its README)",
        path.display()
    );
    path
}

/// Runs `sitetwin <args>`, requires success, and parses the JSON object on its last line.
fn sitetwin_json(args: &[&str]) -> serde_json::Value {
    let out = sitetwin(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    last_json_line(&out)
}

fn last_json_line(out: &Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {stdout}"))
}

#[test]
fn bench_codec_json_on_the_real_livox_frame_keeps_the_error_bound() {
    let input = real("livox_frame.pcd");
    let v = sitetwin_json(&[
        "bench",
        "codec",
        "--input",
        &input.display().to_string(),
        "--resolution-m",
        "0.01",
        "--intensity-bits",
        "8",
        "--repeat",
        "3",
        "--json",
    ]);
    for key in [
        "points",
        "bytes",
        "bytes_per_point",
        "max_error_m",
        "encode_mpts_s",
        "decode_mpts_s",
    ] {
        assert!(
            v.get(key).is_some_and(|x| x.is_number()),
            "missing {key}: {v}"
        );
    }
    assert_eq!(v["points"], 115_385);
    let max_error = v["max_error_m"].as_f64().unwrap_or(f64::NAN);
    // Half the resolution plus float32 rounding at ≈144 m (ulp 15 µm).
    assert!(max_error <= 0.005 + 1e-5, "max error {max_error}");
    let bpp = v["bytes_per_point"].as_f64().unwrap_or(f64::NAN);
    assert!(bpp > 0.5 && bpp < 6.0, "bytes per point {bpp}");
}

#[test]
fn bench_codec_reads_laz_and_ply() {
    for file in ["autzen_trim.laz", "small_gicp_source.ply", "simple.las"] {
        let v = sitetwin_json(&[
            "bench",
            "codec",
            "--input",
            &real(file).display().to_string(),
            "--repeat",
            "1",
            "--json",
        ]);
        assert!(v["points"].as_u64().unwrap_or(0) > 1000, "{file}");
    }
}

#[test]
fn a_missing_or_garbage_input_is_a_clear_error_not_a_crash() -> std::io::Result<()> {
    let out = sitetwin(&[
        "bench",
        "codec",
        "--input",
        "/nonexistent/cloud.pcd",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/cloud.pcd"), "{err}");

    let dir = tempfile::tempdir()?;
    let garbage = dir.path().join("garbage.pcd");
    std::fs::write(&garbage, b"VERSION .7\nFIELDS x y\nnot a header\n")?;
    let out = sitetwin(&["bench", "codec", "--input", &garbage.display().to_string()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
    Ok(())
}

#[test]
fn demo_runs_end_to_end_and_its_map_matches_ground_truth() -> std::io::Result<()> {
    let dir = tempfile::tempdir()?;
    let out_dir = dir.path().join("data");
    let v = sitetwin_json(&[
        "demo",
        "--duration-s",
        "2",
        "--points-per-frame",
        "6000",
        "--out",
        &out_dir.display().to_string(),
        "--json",
    ]);
    assert_eq!(v["frames"], 20);
    assert_eq!(
        v["hub_frames"], 20,
        "every frame crosses Zenoh and is fused: {v}"
    );
    assert_eq!(v["decode_errors"], 0);
    assert_eq!(v["points"], v["hub_points"]);
    // The mean of noisy returns (σ = 2 cm) per 5 cm cell on the true terrain.
    let rms = v["map_rms_error_m"].as_f64().unwrap_or(f64::NAN);
    assert!(rms < 0.02, "map RMS error vs truth {rms} m");
    assert!(v["rows_written"].as_u64().unwrap_or(0) >= 3, "{v}");
    assert!(out_dir.join("pipeline_stats/site=demo").is_dir());
    assert!(out_dir.join("map_coverage/site=demo").is_dir());
    Ok(())
}

#[test]
fn demo_runs_every_named_scenario_with_one_edge_agent_per_sensor() -> std::io::Result<()> {
    let dir = tempfile::tempdir()?;
    // (scenario, duration, sources, frames): cab LiDARs at 10 Hz, the profilometer at 25 Hz, masts every
    // 2 s (pit and stand), three frames once a simulated hour (columns), or once a minute (site).
    for (scenario, duration, sources, frames) in [
        ("grading", "1.5", 1, 15),
        ("loading", "1.5", 8, 15 + 38 + 6),
        ("columns", "7200", 3, 18),
        ("site", "1", 7, 10 + 10 + 25 + 4),
    ] {
        let out_dir = dir.path().join(scenario);
        let v = sitetwin_json(&[
            "demo",
            "--scenario",
            scenario,
            "--duration-s",
            duration,
            "--out",
            &out_dir.display().to_string(),
            "--json",
        ]);
        assert_eq!(v["scenario"], scenario);
        assert_eq!(v["sources"], sources, "{scenario}: {v}");
        assert_eq!(v["frames"], frames, "{scenario}: {v}");
        assert_eq!(v["hub_frames"], frames, "{scenario}: every frame is fused");
        assert_eq!(v["decode_errors"], 0);
        assert!(v["truth"].is_object(), "{v}");
        // Every mast is registered from the spheres or reported with the reason it was not (1.5 s of
        // loading is one scan each: too few frames, so the nominal extrinsic is used).
        let registration = v["registration"].as_array().expect("a registration array");
        let masts = ["loading", "columns", "site"].contains(&scenario);
        assert_eq!(registration.is_empty(), !masts, "{scenario}: {v}");
        for r in registration {
            assert!(
                r["source"].as_str().is_some_and(|s| s.starts_with("mast")),
                "{r}"
            );
            assert!(r["registered"].as_bool().is_some(), "{r}");
            assert!(r["registered"] == true || r["reason"].is_string(), "{r}");
        }
        // Cab LiDARs see their own parked arm during the drive-in; the self-filter removes it.
        let filtered = v["self_filtered_points"].as_u64().unwrap_or(0);
        if scenario != "columns" {
            assert!(
                filtered > 100,
                "{scenario}: {filtered} points self-filtered"
            );
        } else {
            assert_eq!(filtered, 0, "masts have no arm");
        }
        assert!(out_dir.join("pipeline_stats/site=demo").is_dir());
    }
    let out = sitetwin(&["demo", "--scenario", "quarry", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("unknown scenario") && stderr.contains("grading"),
        "{stderr}"
    );
    Ok(())
}

#[test]
fn invalid_service_configs_fail_fast_with_the_reason() -> std::io::Result<()> {
    let dir = tempfile::tempdir()?;
    let cases = [
        ("edge", "[codec]\nresolution_m = 0.0\n", "resolution"),
        ("edge", "site = \"a/b\"\n", "site"),
        ("edge", "scenario = \"quarry\"\n", "unknown scenario"),
        (
            "edge",
            "scenario = \"loading\"\nsource = \"mast9\"\n",
            "no sensor with source name",
        ),
        ("hub", "[grid]\ncell_size_m = -1.0\n", "cell_size_m"),
        ("analytics", "flush_interval_s = 0.0\n", "flush_interval_s"),
    ];
    for (service, toml, needle) in cases {
        let path = dir.path().join(format!("{service}.toml"));
        std::fs::write(&path, toml)?;
        let out = sitetwin(&[service, "--config", &path.display().to_string()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{service} {toml:?}: {err}");
        assert!(err.contains(needle), "{service}: {err}");
    }
    Ok(())
}

#[test]
fn bench_raycast_json_reports_rays_rate_and_threads() {
    let v = sitetwin_json(&[
        "bench",
        "raycast",
        "--rays",
        "20000",
        "--threads",
        "2",
        "--json",
    ]);
    assert_eq!(v["rays"], 20_000);
    assert_eq!(v["threads"], 2);
    assert!(v["rays_per_s"].as_f64().unwrap_or(0.0) > 0.0, "{v}");
    // The cab LiDAR is pitched 15° down over flat-ish ground: most rays hit.
    let hits = v["hit_share"].as_f64().unwrap_or(0.0);
    assert!((0.5..=1.0).contains(&hits), "hit share {hits}");
}

/// `target_from_source` of an `align --json` object: its numbers, row-major.
fn row_major(v: &serde_json::Value) -> Vec<f64> {
    v["target_from_source"]
        .as_array()
        .expect("an array")
        .iter()
        .filter_map(|x| x.as_f64())
        .collect()
}

#[test]
fn align_json_on_the_small_gicp_pair_has_the_contract_keys_and_lands_on_the_truth() {
    let source = real("small_gicp_source.ply").display().to_string();
    let target = real("small_gicp_target.ply").display().to_string();
    for method in ["gicp", "icp"] {
        let v = sitetwin_json(&["align", &source, &target, "--method", method, "--json"]);
        let keys = [
            "target_from_source",
            "fitness",
            "rmse_m",
            "iterations",
            "converged",
            "time_ms",
        ];
        let object = v.as_object().expect("one JSON object");
        assert_eq!(object.len(), keys.len(), "{v}");
        let m = row_major(&v);
        assert_eq!(m.len(), 16, "{v}");
        // Row-major: the last row is 0 0 0 1 and the translation is the last column; the small_gicp
        // ground truth has t ≈ (0.489, 0.121, −0.025) m, coarse to 0.2 m.
        assert_eq!(&m[12..], &[0.0, 0.0, 0.0, 1.0]);
        let truth = [0.488882, 0.121214, -0.0253342];
        let t_err =
            ((m[3] - truth[0]).powi(2) + (m[7] - truth[1]).powi(2) + (m[11] - truth[2]).powi(2))
                .sqrt();
        assert!(t_err < 0.2, "{method}: {t_err} m from the truth: {v}");
        assert_eq!(v["converged"], true, "{v}");
        assert!(
            v["fitness"].as_f64().is_some_and(|f| f > 0.8 && f <= 1.0),
            "{v}"
        );
        assert!(
            v["rmse_m"].as_f64().is_some_and(|r| r > 0.0 && r < 1.0),
            "{v}"
        );
        assert!(v["iterations"].as_u64().is_some_and(|i| i >= 1), "{v}");
        assert!(v["time_ms"].as_f64().is_some_and(|t| t > 0.0), "{v}");
    }
}

#[test]
fn align_names_a_bad_file() {
    let source = real("small_gicp_source.ply").display().to_string();
    let out = sitetwin(&["align", &source, "/nonexistent/target.ply"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/target.ply"));
}

/// `--method ransac` needs no initial guess: the small_gicp target turned by 120° and moved 6 m is found
/// from the identity (FPFH + RANSAC, then GICP), within the truth file's coarse tolerance.
#[test]
fn align_ransac_finds_a_pair_turned_far_from_the_identity() {
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
    let source = real("small_gicp_source.ply");
    let target = sitetwin_formats::read_cloud(&real("small_gicp_target.ply")).expect("target");
    let moved_from_target = Isometry3::from_parts(
        Translation3::new(5.0, -3.0, 0.5),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 120f64.to_radians()),
    );
    let mut moved = target.cloud.clone();
    for p in &mut moved.xyz {
        let q = moved_from_target * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        *p = [q.x as f32, q.y as f32, q.z as f32];
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let moved_path = dir.path().join("moved.ply");
    std::fs::write(&moved_path, sitetwin_formats::write_ply_binary(&moved)).expect("write");
    let v = sitetwin_json(&[
        "align",
        &source.display().to_string(),
        &moved_path.display().to_string(),
        "--method",
        "ransac",
        "--voxel-m",
        "0.5",
        "--json",
    ]);
    let m = row_major(&v);
    let found = nalgebra::Matrix4::from_row_slice(&m);
    // The truth file's target_from_source, then the move.
    let file = std::fs::read_to_string(real("small_gicp_T_target_source.txt")).expect("truth");
    let numbers: Vec<f64> = file
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(numbers.len(), 16, "{file}");
    let truth = moved_from_target.to_homogeneous() * nalgebra::Matrix4::from_row_slice(&numbers);
    let dt = (found.fixed_view::<3, 1>(0, 3) - truth.fixed_view::<3, 1>(0, 3)).norm();
    let dr = found.fixed_view::<3, 3>(0, 0).transpose() * truth.fixed_view::<3, 3>(0, 0);
    let angle_deg = ((dr.trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    assert!(
        dt < 0.2 && angle_deg < 2.5,
        "{dt} m, {angle_deg}° from the truth: {v}"
    );
    assert_eq!(v["converged"], true, "{v}");
}

#[test]
fn inspect_reports_a_damaged_laz_chunk_and_a_truncated_pcd_by_place() -> std::io::Result<()> {
    let dir = tempfile::tempdir()?;
    let intact = real("autzen_trim.laz");
    let whole = sitetwin_json(&["inspect", &intact.display().to_string(), "--json"]);
    assert_eq!(whole["kind"], "laz", "{whole}");
    assert_eq!(
        (whole["points"].as_u64(), whole["declared_points"].as_u64()),
        (Some(110_000), Some(110_000))
    );
    assert!(whole["damage"].is_null(), "{whole}");
    assert!(
        whole["crs"].as_str().is_some_and(|c| c.contains("Lambert")),
        "{whole}"
    );

    // 16 bytes overwritten in the middle of the file: inside the second of its three chunks
    // (50 000, 50 000 and 10 000 points).
    let mut bytes = std::fs::read(&intact)?;
    let mid = bytes.len() / 2;
    bytes[mid..mid + 16].fill(0xa5);
    let damaged = dir.path().join("damaged.laz");
    std::fs::write(&damaged, &bytes)?;
    let report = sitetwin_json(&["inspect", &damaged.display().to_string(), "--json"]);
    assert_eq!(report["points"], 60_000, "{report}");
    assert_eq!(report["damage"]["points_lost"], 50_000, "{report}");
    let lost = &report["damage"]["lost_chunks"][0];
    assert_eq!(lost["chunk"], 1, "{report}");
    assert!(
        lost["offset"].as_u64().is_some_and(|o| o < mid as u64),
        "{report}"
    );
    let text = sitetwin(&["inspect", &damaged.display().to_string()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("DAMAGED: 50000 points lost") && text.contains("chunk 1 at byte"),
        "{text}"
    );

    // A PCD whose data section is short is refused, naming the file and the shortfall.
    let pcd = std::fs::read(real("livox_frame.pcd"))?;
    let cut = dir.path().join("cut.pcd");
    std::fs::write(&cut, &pcd[..pcd.len() / 2])?;
    let out = sitetwin(&["inspect", &cut.display().to_string()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cut.pcd") && err.contains("truncated"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    Ok(())
}

#[test]
fn a_demo_on_a_taken_port_fails_naming_listen_and_a_free_port_is_printed() -> std::io::Result<()> {
    let taken = std::net::TcpListener::bind("127.0.0.1:0")?;
    let endpoint = format!("tcp/{}", taken.local_addr()?);
    let dir = tempfile::tempdir()?;
    let out_dir = dir.path().display().to_string();
    let out = sitetwin(&[
        "demo",
        "--duration-s",
        "1",
        "--out",
        &out_dir,
        "--listen",
        &endpoint,
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--listen") && err.contains(&endpoint), "{err}");

    let out = sitetwin(&[
        "demo",
        "--duration-s",
        "1",
        "--points-per-frame",
        "2000",
        "--out",
        &out_dir,
        "--listen",
        "tcp/127.0.0.1:0",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let printed = err
        .lines()
        .find_map(|l| l.split("listening on tcp/127.0.0.1:").nth(1))
        .and_then(|port| port.trim().parse::<u16>().ok());
    assert!(printed.is_some_and(|p| p != 0), "no port printed: {err}");
    Ok(())
}

#[test]
fn a_demo_of_duration_zero_runs_until_ctrl_c_then_finishes_what_it_read() -> std::io::Result<()> {
    use std::io::{BufRead, BufReader, Read};
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir()?;
    let mut child = Command::new(common::sitetwin_bin())
        .args(["demo", "--duration-s", "0", "--points-per-frame", "4000"])
        .args(["--json", "--out"])
        .arg(dir.path())
        .env("SITETWIN_LISTEN", "tcp/127.0.0.1:0")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let stderr = child.stderr.take().expect("piped stderr");
    let (lines_tx, lines_rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = lines_tx.send(line);
        }
    });
    let mut seen = Vec::new();
    while !seen
        .iter()
        .any(|l: &String| l.contains("running until Ctrl-C"))
    {
        match lines_rx.recv_timeout(std::time::Duration::from_secs(60)) {
            Ok(line) => seen.push(line),
            Err(e) => panic!("no start line ({e}): {seen:?}"),
        }
    }
    // Long enough for frames to flow past the services' start (a 60 s demo runs in about 30 s).
    std::thread::sleep(std::time::Duration::from_secs(8));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()?;
    assert!(killed.success());
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .expect("piped stdout")
        .read_to_string(&mut stdout)?;
    let status = child.wait()?;
    seen.extend(lines_rx.try_iter());
    assert!(status.success(), "{status}: {seen:#?}");
    assert!(seen.iter().any(|l| l.contains("Ctrl-C: ending the inputs")));
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON summary");
    let duration_s = summary["duration_s"].as_f64().unwrap_or(f64::NAN);
    let frames = summary["frames"].as_u64().unwrap_or(0);
    // The span reached: more than the first seconds, far less than the 30 days asked for.
    assert!(duration_s > 1.0 && duration_s < 600.0, "{summary}");
    // Every frame read was fused (10 frames per simulated second), and the archive was written.
    assert!(frames as f64 >= 10.0 * duration_s - 1.0, "{summary}");
    assert_eq!(summary["hub_frames"], summary["frames"], "{summary}");
    assert!(
        summary["files_written"].as_u64().unwrap_or(0) > 0,
        "{summary}"
    );
    assert!(
        summary["map_rms_error_m"].as_f64().unwrap_or(1.0) < 0.05,
        "{summary}"
    );
    Ok(())
}
