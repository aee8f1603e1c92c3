//! A corrupt frame on the wire is counted and skipped; the hub keeps fusing what follows.
//! Real Zenoh sessions on loopback: a router and two clients.

mod common;
use common::free_port;
use common::wait_until;

use sitetwin_bus::{Bus, ZenohConfig};
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_fusion_hub::{FusionHub, HubConfig};
use sitetwin_proto::codec::CodecSpec;
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::CloudFrame;
use sitetwin_proto::WireMessage;
use std::time::Duration;

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// A router, a hub of site `t` with `admission` (its own session) and an edge's session, on a free port.
struct Site {
    buses: [Bus; 3],
    metrics: std::sync::Arc<sitetwin_fusion_hub::HubMetrics>,
    stop: tokio::sync::watch::Sender<bool>,
    task: tokio::task::JoinHandle<
        Result<sitetwin_fusion_hub::HubReport, sitetwin_fusion_hub::HubError>,
    >,
}

impl Site {
    async fn start(
        port_hint: u16,
        admission: sitetwin_fusion_hub::AdmissionConfig,
    ) -> Result<Self, Box<dyn std::error::Error>> {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port(port_hint));
        let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
        let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
        let edge_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
        let config = HubConfig {
            site: "t".into(),
            wait_for_subscribers_s: 0.0,
            admission,
            ..HubConfig::default()
        };
        let hub = FusionHub::new(config, hub_bus.clone());
        let metrics = hub.metrics();
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(hub.run(stop_rx));
        Ok(Self {
            buses: [edge_bus, hub_bus, router],
            metrics,
            stop,
            task,
        })
    }

    fn edge(&self) -> &Bus {
        &self.buses[0]
    }

    /// The edge's publisher of source `good`'s clouds, once the hub subscribes to it.
    async fn good_publisher(
        &self,
    ) -> Result<sitetwin_bus::TypedPublisher<CloudFrame>, Box<dyn std::error::Error>> {
        let good = self
            .edge()
            .publisher::<CloudFrame>(
                keys::edge("t", "good", EdgeTopic::Cloud)?,
                sitetwin_bus::Qos::BULK,
            )
            .await?;
        assert!(
            good.wait_for_subscribers(Duration::from_secs(20)).await,
            "hub subscribed"
        );
        Ok(good)
    }

    /// Stops the hub and closes every session; the hub's report.
    async fn stop(self) -> Result<sitetwin_fusion_hub::HubReport, Box<dyn std::error::Error>> {
        let _ = self.stop.send(true);
        let report = self.task.await??;
        for bus in self.buses {
            bus.close().await?;
        }
        Ok(report)
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn corrupt_frames_are_counted_and_the_hub_keeps_fusing() -> TestResult {
    let site = Site::start(17447, Default::default()).await?;
    let (edge_bus, metrics) = (site.edge(), &site.metrics);

    let bad_key = keys::edge("t", "bad", EdgeTopic::Cloud)?;
    let good = site.good_publisher().await?;

    // Garbage, a frame with a truncated payload, then a valid frame 2 m under the sensor.
    edge_bus
        .session()
        .put(&bad_key, vec![0xffu8, 0x00, 0x13])
        .await
        .map_err(|e| e.to_string())?;
    let cloud = PointCloud::from_xyz(vec![[0.0, 0.0, -2.0], [0.2, 0.0, -2.0]]);
    let mut frame = CloudFrame::with_cloud(
        "t",
        "bad",
        "l",
        0,
        1,
        &cloud,
        CodecSpec::default(),
        Some(Iso3::identity()),
    )?;
    frame.payload.truncate(frame.payload.len() / 2);
    edge_bus
        .session()
        .put(&bad_key, frame.encode())
        .await
        .map_err(|e| e.to_string())?;
    let valid = CloudFrame::with_cloud(
        "t",
        "good",
        "l",
        0,
        1,
        &cloud,
        CodecSpec::default(),
        Some(Iso3::translation(5.0, 5.0, 3.0)),
    )?;
    good.put(&valid).await?;

    assert!(
        wait_until(Duration::from_secs(20), || metrics.frames("good") == 1).await,
        "valid frame fused"
    );
    let counters = metrics.snapshot();
    assert_eq!(
        counters.get("bad").map(|c| c.decode_errors),
        Some(2),
        "both corrupt messages counted"
    );
    let report = site.stop().await?;
    assert_eq!(
        (report.frames, report.points, report.decode_errors),
        (1, 2, 2)
    );
    // The valid points landed where site_from_sensor puts them: z = 3 − 2 = 1 m.
    assert_eq!(report.map.height_at(5.0, 5.0), Some(1.0));
    Ok(())
}

/// A frame of `source` with `cloud`, stamped `stamp_ns`, 2 m under a sensor at (5, 5, 3).
fn frame_of(
    source: &str,
    seq: u64,
    stamp_ns: i64,
    cloud: &PointCloud,
) -> Result<CloudFrame, Box<dyn std::error::Error>> {
    Ok(CloudFrame::with_cloud(
        "t",
        source,
        "l",
        seq,
        stamp_ns,
        cloud,
        CodecSpec::default(),
        Some(Iso3::translation(5.0, 5.0, 3.0)),
    )?)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_future_foreign_version_and_non_finite_input_is_counted_and_good_frames_fused(
) -> TestResult {
    let admission = sitetwin_fusion_hub::AdmissionConfig {
        max_frame_bytes: 2048,
        max_future_s: 60.0,
    };
    let site = Site::start(17547, admission).await?;
    let (edge_bus, metrics) = (site.edge(), &site.metrics);
    let put = |source: &'static str, bytes: Vec<u8>| {
        let session = edge_bus.session().clone();
        async move {
            let key = keys::edge("t", source, EdgeTopic::Cloud).map_err(|e| e.to_string())?;
            session.put(&key, bytes).await.map_err(|e| e.to_string())
        }
    };
    let good = site.good_publisher().await?;

    let now = sitetwin_bus::unix_now_ns();
    let small = PointCloud::from_xyz(vec![[0.0, 0.0, -2.0], [0.2, 0.0, -2.0]]);
    // Over 4 KiB: 2 000 points spread over 40 m.
    let big = PointCloud::from_xyz(
        (0..2000)
            .map(|i| {
                [
                    (i % 97) as f32 * 0.41,
                    (i / 97) as f32 * 0.37,
                    -2.0 - (i % 7) as f32 * 0.1,
                ]
            })
            .collect(),
    );
    let oversized = frame_of("big", 0, now, &big)?.encode();
    assert!(oversized.len() > 2048, "{} bytes", oversized.len());
    put("big", oversized).await?;
    // Stamped two hours ahead (a clock set wrong).
    put(
        "future",
        frame_of("future", 0, now + 7_200_000_000_000, &small)?.encode(),
    )
    .await?;
    // Schema major version 2: field 1 (varint) is the first thing the encoding holds.
    let mut foreign = frame_of("foreign", 0, now, &small)?.encode();
    assert_eq!(
        &foreign[..2],
        &[0x08, 0x01],
        "schema_major = 1 leads the message"
    );
    foreign[1] = 0x02;
    put("foreign", foreign).await?;
    // NaN and infinite points among good ones: the good ones are fused, the others counted.
    let mixed = PointCloud::from_xyz(vec![
        [0.0, 0.0, -2.0],
        [f32::NAN, 0.0, -2.0],
        [0.0, f32::INFINITY, -2.0],
        [0.2, 0.0, -2.0],
    ]);
    good.put(&frame_of("good", 0, now, &mixed)?).await?;
    good.put(&frame_of("good", 1, now + 100_000_000, &small)?)
        .await?;

    assert!(
        wait_until(Duration::from_secs(20), || metrics.frames("good") == 2).await,
        "good frames fused after the bad ones: {:?}",
        metrics.snapshot().get("good")
    );
    let counters = metrics.snapshot();
    let of = |s: &str| counters.get(s).cloned().unwrap_or_default();
    assert_eq!((of("big").oversized, of("big").frames), (1, 0));
    assert_eq!((of("future").future_stamps, of("future").frames), (1, 0));
    assert_eq!(
        (
            of("foreign").version_mismatches,
            of("foreign").decode_errors,
            of("foreign").frames
        ),
        (1, 1, 0)
    );
    // The codec marks points it cannot quantise invalid and decodes them as NaN: both are counted,
    // and only the finite two of that frame reach the map.
    let good_counters = of("good");
    assert_eq!(good_counters.decode_errors, 0);
    assert_eq!(good_counters.non_finite_points, 2);
    let report = site.stop().await?;
    assert_eq!(report.map.height_at(5.0, 5.0), Some(1.0));
    Ok(())
}
