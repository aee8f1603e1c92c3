//! A hub restart: the map saved at shutdown is the map the next hub starts from, bit for bit, and the
//! edges' resends of frames the snapshot holds are recognised (its stream table) and not fused twice.
//! Real Zenoh sessions on loopback: a router, a hub client per run and an edge client.

mod common;
use common::free_port;
use common::wait_until;

use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_fusion_hub::snapshot::format::{encode_body, SnapshotMeta};
use sitetwin_fusion_hub::snapshot::SnapshotConfig;
use sitetwin_fusion_hub::{FusionHub, HubConfig, HubReport};
use sitetwin_proto::codec::CodecSpec;
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{CloudFrame, Health};
use sitetwin_proto::WireMessage;
use std::path::Path;
use std::time::{Duration, Instant};

type TestResult<T = ()> = Result<T, Box<dyn std::error::Error>>;

const SOURCES: [&str; 2] = ["mast", "cab"];
const FRAMES_PER_SOURCE: u64 = 3;
/// The true ground: a plane at 0.3 m.
const GROUND_M: f32 = 0.3;

/// Frame `seq` of `source`: 8000 points of the ground with σ = 1 cm noise (uniform of that deviation) over
/// the 1.6 m square under a sensor 10 m above (2, 1.5) — about 8 points a 5 cm cell; stamps 50 ms apart,
/// the sources interleaved.
fn frame(source_index: usize, seq: u64) -> TestResult<CloudFrame> {
    let mut state =
        0x9e37_79b9_7f4a_7c15u64 ^ (seq * 2 + source_index as u64 + 1).wrapping_mul(0x2545_f491);
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u32 << 24) as f32
    };
    let xyz: Vec<[f32; 3]> = (0..8000)
        .map(|_| {
            let z = GROUND_M - 10.0 + (next() - 0.5) * 0.0346;
            [next() * 1.6 - 0.8, next() * 1.6 - 0.8, z]
        })
        .collect();
    let cloud = PointCloud::from_xyz(xyz);
    let stamp_ns = (seq as i64 * 2 + source_index as i64) * 50_000_000;
    Ok(CloudFrame::with_cloud(
        "t",
        SOURCES[source_index],
        "l",
        seq,
        stamp_ns,
        &cloud,
        CodecSpec::default(),
        Some(Iso3::translation(2.0, 1.5, 10.0)),
    )?)
}

/// Runs a hub on `dir`'s snapshots, sends `frames` (then waits until all are fused), stops it, and
/// returns its report with every `Health` it published.
async fn run_hub(
    endpoint: &str,
    dir: &Path,
    frames: &[CloudFrame],
) -> TestResult<(HubReport, Vec<Health>)> {
    let hub_bus = Bus::open(&ZenohConfig::client_of(endpoint)).await?;
    let edge_bus = Bus::open(&ZenohConfig::client_of(endpoint)).await?;
    let health = edge_bus
        .subscribe(&keys::service_health("t", "hub")?)
        .await?;
    let config = HubConfig {
        site: "t".into(),
        wait_for_subscribers_s: 0.0,
        snapshot: SnapshotConfig {
            dir: Some(dir.to_path_buf()),
            ..SnapshotConfig::default()
        },
        ..HubConfig::default()
    };
    let hub = FusionHub::new(config, hub_bus.clone());
    let metrics = hub.metrics();
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let task = tokio::spawn(hub.run(stop_rx));
    let mut publishers = Vec::new();
    for source in SOURCES {
        let key = keys::edge("t", source, EdgeTopic::Cloud)?;
        let publisher = edge_bus.publisher::<CloudFrame>(key, Qos::BULK).await?;
        assert!(
            publisher
                .wait_for_subscribers(Duration::from_secs(20))
                .await,
            "hub subscribed"
        );
        publishers.push(publisher);
    }
    for f in frames {
        let i = SOURCES.iter().position(|s| *s == f.source).unwrap_or(0);
        publishers[i].put(f).await?;
    }
    // Fused, or recognised as already in the restored map.
    let done = || {
        let counters = metrics.snapshot();
        counters
            .values()
            .map(|c| c.frames + c.duplicates)
            .sum::<u64>()
    };
    assert!(
        wait_until(Duration::from_secs(30), || done() == frames.len() as u64).await,
        "frames fused or recognised"
    );
    let _ = stop.send(true);
    let report = task.await??;
    let mut healths = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while healths
        .last()
        .is_none_or(|h: &Health| h.gauges.get("snapshots_written") != Some(&1.0))
    {
        let Ok(Ok(sample)) = tokio::time::timeout_at(
            tokio::time::Instant::from_std(deadline),
            health.recv_async(),
        )
        .await
        else {
            return Err("the hub's final Health did not arrive".into());
        };
        healths.push(Health::decode(&sample.payload().to_bytes())?);
    }
    for bus in [edge_bus, hub_bus] {
        bus.close().await?;
    }
    Ok((report, healths))
}

fn body(report: &HubReport) -> Vec<u8> {
    encode_body(&report.map.snapshot(), &SnapshotMeta::default())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restarted_hub_starts_from_the_shutdown_snapshot_and_resends_keep_heights() -> TestResult
{
    let endpoint = format!("tcp/127.0.0.1:{}", free_port(17448));
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let dir = tempfile::tempdir()?;
    let mut frames = Vec::new();
    for seq in 0..FRAMES_PER_SOURCE {
        for s in 0..SOURCES.len() {
            frames.push(frame(s, seq)?);
        }
    }

    // First run: fuse six frames, snapshot at shutdown.
    let (first, _) = run_hub(&endpoint, dir.path(), &frames).await?;
    assert!(first.observed_cells > 900, "{} cells", first.observed_cells);
    // Second run, no frames: the map it starts from (and saves again) is the first one, every layer.
    let (second, healths) = run_hub(&endpoint, dir.path(), &[]).await?;
    assert_eq!(body(&second), body(&first));
    let restored = healths
        .iter()
        .filter_map(|h| h.gauges.get("snapshot_restored_cells"))
        .next_back();
    assert_eq!(restored, Some(&(first.observed_cells as f64)));
    assert!(healths
        .iter()
        .all(|h| h.gauges.get("snapshot_errors") == Some(&0.0)));

    // Third run: the edges resend every frame (fused before the restart). The snapshot's stream table
    // says the map holds seqs 0..3 of both sources, so every resend is a duplicate and the map stays the
    // first run's, bit for bit. (A version 1 snapshot has no table; core's
    // `refusing_resent_frames_after_a_restore_keeps_heights_within_2_mm_of_before` covers that case.)
    let (third, healths) = run_hub(&endpoint, dir.path(), &frames).await?;
    let duplicates = healths
        .last()
        .and_then(|h| h.gauges.get("duplicate_frames").copied());
    assert_eq!(duplicates, Some(frames.len() as f64));
    assert_eq!(third.frames, 0, "nothing fused twice");
    assert_eq!(body(&third), body(&first));
    let mut error_m = 0.0f32;
    for (key, cells) in third.map.tiles() {
        let Some(b) = third.map.export_tile(key) else {
            return Err(format!("tile {key:?} lost").into());
        };
        for i in (0..cells.len()).filter(|&i| b.count[i] > 0) {
            error_m = error_m.max((b.height_m[i] - GROUND_M).abs());
        }
    }
    assert!(error_m < 0.02, "a height is {error_m} m off the ground");
    let files = std::fs::read_dir(dir.path())?.flatten().count();
    assert_eq!(files, 2, "keep = 2 snapshots, nothing else");
    router.close().await?;
    Ok(())
}
