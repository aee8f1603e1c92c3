//! The hub publishes each fused frame's registered, voxel-filtered points in the site frame. Real Zenoh
//! sessions on loopback: a router, the hub, an edge and an analysis client subscribed to every source's
//! site-frame cloud.
//!
//! Ground truth: points built in the site frame at 5 cm voxel centres, each followed by a second point 1 cm
//! away in the same voxel, sent in a rotated and shifted sensor frame. The site cloud must hold exactly the
//! first point of each voxel, in order. Tolerance 1.5 mm per coordinate: the edge codec at 1 mm (≤ 0.5 mm
//! per sensor axis, ≤ 0.87 mm once rotated), the hub's codec at 1 mm (≤ 0.5 mm), and f32 rounding.

mod common;
use common::free_port;

use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_fusion_hub::{FusionHub, HubConfig};
use sitetwin_proto::codec::CodecSpec;
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::CloudFrame;
use sitetwin_proto::WireMessage;
use std::time::Duration;

const SITE: &str = "c";
const VOXEL_M: f64 = 0.05;
const TOL_M: f32 = 0.0015;
const TIMEOUT: Duration = Duration::from_secs(20);

/// Voxel centres of a 20 × 20 patch at height index `vz`, in the site frame, m.
fn voxel_centres(vz: i32) -> Vec<[f64; 3]> {
    let c = |v: i32| (f64::from(v) + 0.5) * VOXEL_M;
    (100..120)
        .flat_map(|vy| (200..220).map(move |vx| [c(vx), c(vy), c(vz)]))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fused_frames_are_published_in_the_site_frame_one_point_per_voxel(
) -> Result<(), Box<dyn std::error::Error>> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port(17449));
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let edge_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let analysis = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let clouds = analysis.subscribe(&keys::hub_site_cloud_all(SITE)?).await?;
    // The hub puts without declaring a publisher: wait until the router routes the key to the analysis.
    let probe = edge_bus
        .publisher::<CloudFrame>(keys::hub_site_cloud(SITE, "ex1")?, Qos::BULK)
        .await?;
    assert!(
        probe.wait_for_subscribers(TIMEOUT).await,
        "analysis subscribed"
    );
    let config = HubConfig {
        site: SITE.into(),
        wait_for_subscribers_s: 0.0,
        ..HubConfig::default()
    };
    assert_eq!(
        (config.site_cloud.enabled, config.site_cloud.voxel_m),
        (true, VOXEL_M)
    );
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let task = tokio::spawn(FusionHub::new(config, hub_bus.clone()).run(stop_rx));
    let edge = edge_bus
        .publisher::<CloudFrame>(keys::edge(SITE, "ex1", EdgeTopic::Cloud)?, Qos::BULK)
        .await?;
    assert!(edge.wait_for_subscribers(TIMEOUT).await, "hub subscribed");

    let site_from_sensor = Iso3::new(
        nalgebra::Vector3::new(12.0, 6.0, 3.0),
        nalgebra::Vector3::new(0.05, -0.02, 0.3),
    );
    let sensor_from_site = site_from_sensor.inverse();
    let codec = CodecSpec {
        resolution_m: 0.001,
        ..CodecSpec::default()
    };
    let mut sent = Vec::new();
    for (seq, vz) in [(0u64, 20), (1, 24)] {
        let centres = voxel_centres(vz);
        let xyz = centres
            .iter()
            .flat_map(|c| [*c, [c[0] + 0.01, c[1] - 0.01, c[2] + 0.005]])
            .map(|p| {
                let s = sensor_from_site * nalgebra::Point3::new(p[0], p[1], p[2]);
                [s.x as f32, s.y as f32, s.z as f32]
            })
            .collect();
        let stamp_ns = 1_000_000_000 + seq as i64 * 100_000_000;
        let frame = CloudFrame::with_cloud(
            SITE,
            "ex1",
            "ex1/lidar",
            seq,
            stamp_ns,
            &PointCloud::from_xyz(xyz),
            codec,
            Some(site_from_sensor),
        )?;
        edge.put(&frame).await?;
        sent.push((seq, stamp_ns, centres));
    }

    for (seq, stamp_ns, centres) in &sent {
        let sample = tokio::time::timeout(TIMEOUT, clouds.recv_async())
            .await?
            .map_err(|e| e.to_string())?;
        assert_eq!(
            sample.key_expr().as_str(),
            keys::hub_site_cloud(SITE, "ex1")?
        );
        let cloud = CloudFrame::decode(&sample.payload().to_bytes())?;
        assert_eq!(
            (cloud.frame_id.as_str(), cloud.source.as_str()),
            ("site", "ex1")
        );
        assert_eq!((cloud.seq, cloud.stamp_ns), (*seq, *stamp_ns));
        assert_eq!(cloud.site_from_sensor, Some(Iso3::identity()));
        let points = cloud.points()?;
        assert_eq!(points.len(), centres.len(), "one point per voxel");
        for (got, want) in points.xyz.iter().zip(centres) {
            for k in 0..3 {
                let err = (got[k] - want[k] as f32).abs();
                assert!(err <= TOL_M, "seq {seq}: {got:?} vs {want:?}");
            }
        }
    }

    let _ = stop.send(true);
    let report = task.await??;
    assert_eq!(report.frames, 2);
    for bus in [analysis, edge_bus, hub_bus, router] {
        bus.close().await?;
    }
    Ok(())
}
