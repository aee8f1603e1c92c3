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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn corrupt_frames_are_counted_and_the_hub_keeps_fusing(
) -> Result<(), Box<dyn std::error::Error>> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port(17447));
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let edge_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let config = HubConfig {
        site: "t".into(),
        wait_for_subscribers_s: 0.0,
        ..HubConfig::default()
    };
    let hub = FusionHub::new(config, hub_bus.clone());
    let metrics = hub.metrics();
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let task = tokio::spawn(hub.run(stop_rx));

    let bad_key = keys::edge("t", "bad", EdgeTopic::Cloud)?;
    let good = edge_bus
        .publisher::<CloudFrame>(
            keys::edge("t", "good", EdgeTopic::Cloud)?,
            sitetwin_bus::Qos::BULK,
        )
        .await?;
    assert!(
        good.wait_for_subscribers(Duration::from_secs(20)).await,
        "hub subscribed"
    );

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
    let _ = stop.send(true);
    let report = task.await??;
    assert_eq!(
        (report.frames, report.points, report.decode_errors),
        (1, 2, 2)
    );
    // The valid points landed where site_from_sensor puts them: z = 3 − 2 = 1 m.
    assert_eq!(report.map.height_at(5.0, 5.0), Some(1.0));
    for bus in [edge_bus, hub_bus, router] {
        bus.close().await?;
    }
    Ok(())
}
