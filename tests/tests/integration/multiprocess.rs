//! Router, analytics, hub and edge as four OS processes over TCP loopback; the Parquet archive they leave
//! is checked with arrow-rs against what the edge says it sent.

use arrow_array::{Float64Array, StringArray, TimestampNanosecondArray, UInt64Array};
use sitetwin_tests::{column, free_port, read_parquet_dir, wait_for, Service};
use std::path::Path;
use std::time::Duration;

const SITE: &str = "mp";
const SOURCE: &str = "ex1";
/// 3 s of simulation at 10 frames/s.
const FRAMES: u64 = 30;

#[derive(Debug, Clone, PartialEq)]
struct StatRow {
    service: String,
    state: String,
    source: String,
    frames: u64,
    points: u64,
    decode_errors: u64,
    gaps: u64,
}

fn pipeline_rows(path: &Path) -> anyhow::Result<Vec<StatRow>> {
    let mut rows = Vec::new();
    for b in read_parquet_dir(path)? {
        let service = column::<StringArray>(&b, "service")?;
        let state = column::<StringArray>(&b, "state")?;
        let source = column::<StringArray>(&b, "source")?;
        let frames = column::<UInt64Array>(&b, "frames")?;
        let points = column::<UInt64Array>(&b, "points")?;
        let errors = column::<UInt64Array>(&b, "decode_errors")?;
        let gaps = column::<UInt64Array>(&b, "gaps")?;
        for i in 0..b.num_rows() {
            rows.push(StatRow {
                service: service.value(i).to_string(),
                state: state.value(i).to_string(),
                source: source.value(i).to_string(),
                frames: frames.value(i),
                points: points.value(i),
                decode_errors: errors.value(i),
                gaps: gaps.value(i),
            });
        }
    }
    Ok(rows)
}

/// The latest row of a service and source (`pipeline_stats` is a time series; parts sort by time).
fn find<'a>(rows: &'a [StatRow], service: &str, source: &str) -> Option<&'a StatRow> {
    rows.iter()
        .rev()
        .find(|r| r.service == service && r.source == source)
}

#[test]
fn four_processes_over_tcp_archive_every_frame() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let out = d.join("archive");
    let zenoh = format!("[zenoh]\nconnect = [\"{endpoint}\"]\n");
    std::fs::write(
        d.join("analytics.toml"),
        format!(
            "site = \"{SITE}\"\nout_dir = \"{}\"\nflush_interval_s = 0.3\n{zenoh}",
            out.display()
        ),
    )?;
    std::fs::write(
        d.join("hub.toml"),
        format!(
            "site = \"{SITE}\"\npublish_interval_ms = 200\nwait_for_subscribers_s = 30.0\n{zenoh}"
        ),
    )?;
    std::fs::write(
        d.join("edge.toml"),
        format!(
            "site = \"{SITE}\"\nsource = \"{SOURCE}\"\nwait_for_subscribers_s = 60.0\n{zenoh}\
             [sim]\nduration_s = 3.0\npoints_per_frame = 4000\n"
        ),
    )?;
    let cfg = |name: &str| d.join(name).display().to_string();

    let _router = Service::start("router", d, &["router", "--listen", &endpoint])?;
    let (hub_ops, analytics_ops) = (
        format!("127.0.0.1:{}", free_port()?),
        format!("127.0.0.1:{}", free_port()?),
    );
    let mut analytics = Service::start(
        "analytics",
        d,
        &[
            "analytics",
            "--config",
            &cfg("analytics.toml"),
            "--metrics-listen",
            &analytics_ops,
        ],
    )?;
    let mut hub = Service::start(
        "hub",
        d,
        &[
            "hub",
            "--config",
            &cfg("hub.toml"),
            "--metrics-listen",
            &hub_ops,
        ],
    )?;
    let mut edge = Service::start("edge", d, &["edge", "--config", &cfg("edge.toml")])?;

    edge.wait_success(Duration::from_secs(180))?;
    let stats = out.join("pipeline_stats").join(format!("site={SITE}"));
    // The hub's health reaches the archive once it has fused everything the edge reported as sent.
    wait_for(
        "the hub to report every frame",
        Duration::from_secs(60),
        || {
            let rows = pipeline_rows(&stats).ok()?;
            let sent = find(&rows, "edge", SOURCE)
                .filter(|r| r.state == "stopped")?
                .frames;
            (find(&rows, "hub", SOURCE)?.frames == sent).then_some(())
        },
    )?;
    // The hub's /metrics says the same as its archived health; /health says it runs.
    let sent = find(&pipeline_rows(&stats)?, "edge", SOURCE)
        .map(|r| r.frames)
        .unwrap_or_default();
    let metrics = http_get(&hub_ops, "/metrics")?;
    assert!(
        metrics.contains(&format!(
            "sitetwin_hub_frames_total{{source=\"{SOURCE}\"}} {sent}\n"
        )),
        "{metrics}"
    );
    assert!(metrics.contains("# TYPE sitetwin_hub_decode_errors_total counter"));
    assert!(http_get(&hub_ops, "/health")?.contains("\"state\":\"running\""));
    let analytics_metrics = http_get(&analytics_ops, "/metrics")?;
    assert!(
        !analytics_metrics.contains("sitetwin_analytics_tiles_received_total 0\n"),
        "analytics counted no tiles: {analytics_metrics}"
    );
    hub.terminate()?;
    hub.wait_success(Duration::from_secs(30))?;
    wait_for(
        "analytics to archive the hub's final state",
        Duration::from_secs(30),
        || {
            let rows = pipeline_rows(&stats).ok()?;
            (find(&rows, "hub", SOURCE)?.state == "stopped").then_some(())
        },
    )?;
    analytics.terminate()?;
    analytics.wait_success(Duration::from_secs(30))?;

    let rows = pipeline_rows(&stats)?;
    let sent = find(&rows, "edge", SOURCE)
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("no edge row: {rows:?}"))?;
    let fused = find(&rows, "hub", SOURCE)
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("no hub row: {rows:?}"))?;
    assert_eq!(
        sent.frames, FRAMES,
        "the edge publishes every simulated frame"
    );
    assert_eq!(
        fused.frames, sent.frames,
        "no frame is lost between processes"
    );
    assert_eq!(fused.points, sent.points, "every point is fused");
    assert_eq!((fused.decode_errors, fused.gaps), (0, 0));
    assert!(
        sent.points > FRAMES * 3_500,
        "most rays return: {}",
        sent.points
    );

    let coverage = read_parquet_dir(&out.join("map_coverage").join(format!("site={SITE}")))?;
    // Rows in the order analytics wrote them: by capture time, then by tile updates applied (rows of one
    // capture time come from files in no particular order when tiles of that time arrive over several
    // flushes, as compact updates coalesced over the surface group's interval do).
    let mut rows = Vec::new();
    for b in &coverage {
        let t = column::<TimestampNanosecondArray>(b, "time")?;
        let c = column::<UInt64Array>(b, "observed_cells")?;
        let a = column::<Float64Array>(b, "observed_area_m2")?;
        let u = column::<UInt64Array>(b, "tile_updates")?;
        assert!(column::<StringArray>(b, "site_id")?
            .iter()
            .all(|s| s == Some(SITE)));
        for i in 0..b.num_rows() {
            rows.push((t.value(i), u.value(i), c.value(i), a.value(i)));
        }
    }
    rows.sort_by_key(|r| (r.0, r.1));
    let times: Vec<i64> = rows.iter().map(|r| r.0).collect();
    let cells: Vec<u64> = rows.iter().map(|r| r.2).collect();
    let area = rows.last().map_or(0.0, |r| r.3);
    assert!(
        times.len() >= 2,
        "a coverage row per simulated second: {times:?}"
    );
    assert!(
        rows.windows(2).all(|w| w[0].1 < w[1].1),
        "each row applied more tile updates than the one before: {rows:?}"
    );
    assert!(
        cells.windows(2).all(|w| w[0] <= w[1]),
        "observed cells never shrink: {cells:?} at {times:?}"
    );
    // 5 cm cells: 30 frames of a Horizon-class scan cover well over 20 m² of ground.
    assert!(area > 20.0, "observed area {area} m²");
    Ok(())
}

/// `GET <path>` of the service at `addr` (HTTP/1.1), the whole answer.
fn http_get(addr: &str, path: &str) -> anyhow::Result<String> {
    use std::io::{Read, Write};
    let mut stream = std::net::TcpStream::connect(addr)?;
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(stream, "GET {path} HTTP/1.1\r\nhost: {addr}\r\n\r\n")?;
    let mut text = String::new();
    stream.read_to_string(&mut text)?;
    anyhow::ensure!(text.starts_with("HTTP/1.1 200"), "GET {path}: {text}");
    Ok(text)
}
