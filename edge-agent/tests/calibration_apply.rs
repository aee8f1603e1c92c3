//! An edge applies the calibration the hub publishes for it. Real Zenoh sessions on loopback: a router,
//! the hub (which acknowledges the frames), the edge agent with a source of fixed-pose frames, and a
//! client that watches the edge's clouds and publishes one `SensorCalibration` (parent SITE_CORRECTION)
//! on the edge's calibration key, plus a foreign one (another source's name) that must be refused.
//!
//! Frames before the calibration arrives carry stamp 0 and the reported `site_from_sensor`; from the
//! first frame carrying the calibration's stamp on, every frame carries it and `correction · reported`
//! (tolerance 1e-9 m and rad: poses travel as f64). When it arrives depends on scheduling, so the test
//! asserts only the order: unstamped frames, then stamped ones, never back.

use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_edge_agent::source::{InputStats, Source, SourceError, SourceFrame};
use sitetwin_edge_agent::{EdgeAgent, EdgeConfig, PoseConfig, PoseMode};
use sitetwin_fusion_hub::{FusionHub, HubConfig};
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{CalibrationParent, CloudFrame, SensorCalibration};
use sitetwin_proto::WireMessage;
use std::time::Duration;

const SITE: &str = "e";
const SOURCE: &str = "ex1";
const FRAMES: u64 = 120;
const TIMEOUT: Duration = Duration::from_secs(30);

fn site_from_machine() -> Iso3 {
    Iso3::new(
        nalgebra::Vector3::new(20.0, -5.0, 1.0),
        nalgebra::Vector3::new(0.0, 0.0, 0.4),
    )
}

fn machine_from_sensor() -> Iso3 {
    Iso3::translation(0.5, 0.0, 2.5)
}

/// `FRAMES` frames of a 20 × 20 patch of ground, 10 ms apart in wall time so the calibration lands
/// somewhere in the middle.
struct Patch;

impl Source for Patch {
    fn produce(
        &mut self,
        _stats: &InputStats,
        sink: &mut dyn FnMut(SourceFrame) -> bool,
    ) -> Result<(), SourceError> {
        let xyz: Vec<[f32; 3]> = (0..400)
            .map(|i| [2.0 + 0.1 * (i % 20) as f32, 0.1 * (i / 20) as f32, -2.5])
            .collect();
        for k in 0..FRAMES {
            std::thread::sleep(Duration::from_millis(10));
            let frame = SourceFrame {
                stamp_ns: 1_700_000_000_000_000_000 + k as i64 * 100_000_000,
                frame_id: format!("{SOURCE}/lidar"),
                site_from_machine: Some(site_from_machine()),
                machine_from_sensor: machine_from_sensor(),
                joints: Vec::new(),
                cloud: PointCloud::from_xyz(xyz.clone()),
                time_offset_s: None,
                imu: Vec::new(),
                gnss: Vec::new(),
                pose_covariance: None,
            };
            if !sink(frame) {
                break;
            }
        }
        Ok(())
    }

    fn len_hint(&self) -> Option<u64> {
        Some(FRAMES)
    }
}

fn calibration(source: &str, stamp_ns: i64, correction: Iso3) -> SensorCalibration {
    SensorCalibration {
        site: SITE.into(),
        source: source.into(),
        sensor_frame_id: format!("{source}/lidar"),
        stamp_ns,
        parent: CalibrationParent::SiteCorrection,
        parent_from_sensor: correction,
        covariance: None,
        method: "gicp".into(),
        residual_m: 0.1,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_edge_applies_its_calibration_and_stamps_its_frames(
) -> Result<(), Box<dyn std::error::Error>> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let edge_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let client = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let clouds = client
        .subscribe(&keys::edge(SITE, SOURCE, EdgeTopic::Cloud)?)
        .await?;
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let hub_config = HubConfig {
        site: SITE.into(),
        wait_for_subscribers_s: 0.0,
        ..HubConfig::default()
    };
    let hub = tokio::spawn(FusionHub::new(hub_config, hub_bus.clone()).run(stop_rx.clone()));
    let config = EdgeConfig {
        site: SITE.into(),
        source: SOURCE.into(),
        wait_for_subscribers_s: 10.0,
        pose: PoseConfig {
            mode: PoseMode::Truth,
            ..PoseConfig::default()
        },
        ..EdgeConfig::default()
    };
    let agent = EdgeAgent::new(config, edge_bus.clone());
    let metrics = agent.metrics();
    let edge = tokio::spawn(agent.run_source(Patch, stop_rx));

    let reported = site_from_machine() * machine_from_sensor();
    let correction = Iso3::new(
        nalgebra::Vector3::new(0.04, -0.03, 0.01),
        nalgebra::Vector3::new(0.001, -0.002, 0.003),
    );
    let stamp_ns = 42_000;
    let calibrations = client
        .publisher::<SensorCalibration>(
            keys::edge(SITE, SOURCE, EdgeTopic::Calibration)?,
            Qos::STATE,
        )
        .await?;
    let mut seen = Vec::new();
    while (seen.len() as u64) < FRAMES {
        let sample = tokio::time::timeout(TIMEOUT, clouds.recv_async())
            .await?
            .map_err(|e| e.to_string())?;
        let frame = CloudFrame::decode(&sample.payload().to_bytes())?;
        if seen.iter().any(|f: &CloudFrame| f.seq == frame.seq) {
            continue; // a resend
        }
        if frame.seq == 5 {
            calibrations
                .put(&calibration("ex2", stamp_ns + 1, Iso3::identity()))
                .await?;
            calibrations
                .put(&calibration(SOURCE, stamp_ns, correction))
                .await?;
        }
        seen.push(frame);
    }
    seen.sort_by_key(|f| f.seq);
    let first = seen
        .iter()
        .position(|f| f.calibration_stamp_ns != 0)
        .ok_or("no frame carries the calibration")?;
    assert!(first > 5, "applied only after it was sent");
    for (k, f) in seen.iter().enumerate() {
        let want = if k < first {
            assert_eq!(f.calibration_stamp_ns, 0, "seq {}", f.seq);
            reported
        } else {
            assert_eq!(f.calibration_stamp_ns, stamp_ns, "seq {}", f.seq);
            correction * reported
        };
        let got = f.site_from_sensor.ok_or("a pose")?;
        let d = want.inverse() * got;
        assert!(
            d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9,
            "seq {}: {got:?} vs {want:?}",
            f.seq
        );
    }
    edge.await??;
    let _ = stop.send(true);
    let report = hub.await??;
    assert_eq!(report.frames, FRAMES);
    use std::sync::atomic::Ordering::Relaxed;
    assert_eq!(metrics.calibrations_applied.load(Relaxed), 1);
    assert_eq!(
        metrics.calibrations_refused.load(Relaxed),
        1,
        "the foreign one"
    );
    eprintln!(
        "calibration applied from seq {} of {FRAMES}",
        seen[first].seq
    );
    for bus in [client, edge_bus, hub_bus, router] {
        bus.close().await?;
    }
    Ok(())
}
