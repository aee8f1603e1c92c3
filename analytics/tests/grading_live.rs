//! Live grading over a real Zenoh router: map tiles of a half-graded pad in, `GradingSample` and
//! `GradingStatusGrid` out, checked against the surface the tiles were built from.

use sitetwin_analytics::grading::config::{DesignConfig, GradingConfig};
use sitetwin_analytics::{Analytics, AnalyticsConfig};
use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_core::elevation::{ElevationMap, FusionConfig, ScanFrame};
use sitetwin_core::grid::GridSpec;
use sitetwin_proto::keys;
use sitetwin_proto::msg::{GradingSample, GradingStatusGrid, MapGroup, MapTile};
use sitetwin_proto::WireMessage;
use std::time::Duration;
use tokio::sync::watch;

const SITE: &str = "live";
const S: i64 = 1_000_000_000;
/// Capture times start here (2026-01-01), as the simulator's do.
const T0: i64 = 1_767_225_600 * S;

/// The ground: the pad x 1–2 m, y 1–2 m is graded to its design level 0 m for x < 1.5 m and 30 cm high
/// beyond; elsewhere 30 cm.
fn ground_m(x: f64, _y: f64) -> f64 {
    if x < 1.5 {
        0.0
    } else {
        0.3
    }
}

/// A design file of the pad: 10 cm grid points at cell centres, z = 0.
fn write_design(dir: &std::path::Path) -> anyhow::Result<()> {
    let mut text = String::from("x,y,z\n");
    for j in 0..10 {
        for i in 0..10 {
            let (x, y) = (1.05 + 0.1 * f64::from(i), 1.05 + 0.1 * f64::from(j));
            text.push_str(&format!("{x:.2},{y:.2},0.0\n"));
        }
    }
    std::fs::write(dir.join("pad.csv"), text)?;
    Ok(())
}

/// Eight points per 5 cm cell over x, y 0–3.2 m at `stamp_ns`, on [`ground_m`].
fn scan() -> Vec<[f32; 3]> {
    let mut pts = Vec::new();
    for j in 0..64 * 4 {
        for i in 0..64 * 2 {
            let (x, y) = (
                0.0125 + 0.025 * f64::from(i),
                0.00625 + 0.0125 * f64::from(j),
            );
            pts.push([x as f32, y as f32, ground_m(x, y) as f32]);
        }
    }
    pts
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_half_graded_pad_gives_half_its_area_live_and_a_status_grid_that_matches(
) -> anyhow::Result<()> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let dir = tempfile::tempdir()?;
    write_design(dir.path())?;
    let config = AnalyticsConfig {
        site: SITE.into(),
        out_dir: dir.path().join("archive"),
        zenoh: ZenohConfig::client_of(&endpoint),
        grading: GradingConfig {
            interval_s: 1.0,
            ..GradingConfig::default()
        },
        designs: vec![DesignConfig {
            id: "pad".into(),
            file: "pad.csv".into(),
            ..DesignConfig::default()
        }],
        base_dir: dir.path().to_path_buf(),
        ..AnalyticsConfig::default()
    };
    let bus = Bus::open(&config.zenoh).await?;
    let samples = bus.subscribe(&keys::grading_all(SITE)?).await?;
    let grids = bus.subscribe(&keys::grading_status(SITE, "pad")?).await?;
    let (stop, rx) = watch::channel(false);
    let service = tokio::spawn(Analytics::new(config, bus.clone()).run(rx));

    // The hub's side: 4 s of tiles, one revision a second.
    let spec = GridSpec::default();
    let mut map = ElevationMap::new(spec, &FusionConfig::default());
    let src = map.source_id("mast")?;
    let pts = scan();
    let mut publishers = std::collections::BTreeMap::new();
    tokio::time::sleep(Duration::from_millis(500)).await;
    for k in 0..=4 {
        let t = T0 + k * S;
        map.insert_frame(&ScanFrame::new(&pts, [1.6, 1.6, 30.0], t, src))?;
        for sitetwin_core::elevation::TileChanges { key, cells, .. } in map.take_changed() {
            let tile = map
                .export_tile(key)
                .ok_or_else(|| anyhow::anyhow!("tile"))?;
            // Compact updates on the surface group, as the hub publishes them (the first on the empty tile).
            let (rev, group) = (k as u64, MapGroup::Surface);
            let msg = MapTile::update(SITE, group, key, spec, &tile, &cells, rev, rev + 1);
            if let std::collections::btree_map::Entry::Vacant(slot) = publishers.entry(key) {
                let k = keys::hub_map_tile(SITE, group.name(), key)?;
                slot.insert(bus.publisher::<MapTile>(k, Qos::STATE).await?);
            }
            if let Some(p) = publishers.get(&key) {
                p.put(&msg).await?;
            }
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    // A late joiner's `get` on the grading keys returns the newest sample of each key: what a subscriber
    // from the start last received on it.
    let mut received = Vec::new();
    while let Ok(Some(s)) = samples.try_recv() {
        received.push((
            s.key_expr().to_string(),
            s.payload().to_bytes().into_owned(),
        ));
    }
    let newest: std::collections::BTreeMap<_, _> = received.iter().cloned().collect();
    assert!(!newest.is_empty(), "samples before the end");
    let replies = bus
        .get_bytes(
            &keys::grading_all(SITE)?,
            Vec::new(),
            Duration::from_secs(5),
        )
        .await?;
    let mut latest: Vec<Vec<u8>> = replies
        .into_iter()
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::msg)?;
    let mut expected: Vec<Vec<u8>> = newest.into_values().collect();
    latest.sort();
    expected.sort();
    assert_eq!(latest, expected, "one reply per key, its newest sample");

    stop.send(true)?;
    let report = service.await??;

    let mut last_sample = None;
    for (_, payload) in &received {
        last_sample = Some(GradingSample::decode(payload)?);
    }
    while let Ok(Some(s)) = samples.try_recv() {
        last_sample = Some(GradingSample::decode(&s.payload().to_bytes())?);
    }
    let sample = last_sample.ok_or_else(|| anyhow::anyhow!("no GradingSample"))?;
    assert_eq!(
        (sample.site.as_str(), sample.design_id.as_str()),
        (SITE, "pad")
    );
    assert!((sample.design_area_m2 - 1.0).abs() < 1e-9, "{sample:?}");
    assert!((sample.graded_area_m2 - 0.5).abs() < 1e-9, "{sample:?}");
    assert!((sample.percent_complete - 50.0).abs() < 1e-6);
    // Half the pad is 30 cm above design: 0.5 m² × 0.3 m to cut.
    assert!((sample.cut_remaining_m3 - 0.15).abs() < 0.005, "{sample:?}");

    let mut last_grid = None;
    let mut grids_seen = 0;
    while let Ok(Some(s)) = grids.try_recv() {
        last_grid = Some(GradingStatusGrid::decode(&s.payload().to_bytes())?);
        grids_seen += 1;
    }
    let grid = last_grid.ok_or_else(|| anyhow::anyhow!("no GradingStatusGrid"))?;
    assert_eq!(
        grids_seen, report.grading_grids,
        "every grid published arrived"
    );
    assert_eq!((grid.cols, grid.rows), (10, 10));
    assert!((grid.origin_x_m - 1.05).abs() < 1e-9 && (grid.origin_y_m - 1.05).abs() < 1e-9);
    assert_eq!(grid.stamp_ns, sample.stamp_ns);
    for row in 0..10 {
        for col in 0..10 {
            let k = row * 10 + col;
            let x = grid.origin_x_m + grid.cell_m * col as f64;
            let (status, error_mm) = if x < 1.5 { (3, 0) } else { (2, 300) };
            assert_eq!(grid.status[k], status, "({col}, {row})");
            assert!(
                (grid.error_mm[k] - error_mm).abs() <= 2,
                "({col}, {row}): {}",
                grid.error_mm[k]
            );
        }
    }
    drop(router);
    Ok(())
}
