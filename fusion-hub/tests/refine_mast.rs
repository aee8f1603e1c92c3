//! Refinement of a mast against the map, against the simulator's truth. Real Zenoh sessions on loopback:
//! a router, the hub, an edge publishing the `loading` scenario's two pit masts' frames (as their edges
//! would, with each mast's nominal `site_from_sensor`), and a client listening on the refined mast's
//! calibration key.
//!
//! `mast_pit2` is accurate (no extrinsic error) and maps the pit; `mast_pit1` has the scenario's nominal
//! error (3 cm / 0.5°: ≈ 0.1 m at its points) and joins after 20 s, listed in `[refine] fixed_sources`.
//! The site error of a pose is the RMS displacement, between that pose and the truth, of the mast's points
//! of its last frame within 30 m. Measured with seed 42 (default `[refine]` but `interval_s` 4): nominal
//! 128 mm (30 mm / 0.50° at the sensor), refined 17.8 mm (19.8 mm / 0.023°; the first publication 15 mm).
//! Bounds with margin: the nominal error is above 5 cm, the refined one below 2.5 cm, and a
//! `SensorCalibration` with method `gicp` and parent SITE is published. What remains is mostly horizontal
//! translation, which the pit's gentle relief constrains weakly.

mod common;
use common::{free_port, wait_until};

use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_fusion_hub::refine::RefineConfig;
use sitetwin_fusion_hub::{FusionHub, HubConfig};
use sitetwin_proto::codec::CodecSpec;
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{CalibrationParent, CloudFrame, SensorCalibration};
use sitetwin_proto::WireMessage;
use sitetwin_sim::site::{preset, SiteSim};
use std::collections::HashMap;
use std::time::Duration;

const SITE: &str = "r";
const REFINED: &str = "mast_pit1";
const ACCURATE: &str = "mast_pit2";
/// The site error is measured over the points this close to the mast, m: the area it maps for the site.
const WORK_RANGE_M: f32 = 30.0;
const TIMEOUT: Duration = Duration::from_secs(60);

/// RMS over the points of `cloud` (sensor frame) within [`WORK_RANGE_M`] of the distance between its points placed by `a` and by `b`, m.
fn site_error_m(a: &Iso3, b: &Iso3, cloud: &PointCloud) -> f64 {
    let near: Vec<_> = cloud
        .xyz
        .iter()
        .filter(|p| p.iter().map(|v| v * v).sum::<f32>() < WORK_RANGE_M * WORK_RANGE_M)
        .collect();
    let sum: f64 = near
        .iter()
        .map(|p| {
            let p = nalgebra::Point3::from(p.map(f64::from));
            (a * p - b * p).norm_squared()
        })
        .sum();
    (sum / near.len().max(1) as f64).sqrt()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mast_without_spheres_is_refined_against_the_map_of_an_accurate_one(
) -> Result<(), Box<dyn std::error::Error>> {
    let mut scenario = preset("loading", 42).ok_or("loading scenario")?;
    scenario.duration_s = 80.0;
    for mast in &mut scenario.masts {
        if mast.id == ACCURATE {
            mast.extrinsic_error_m = 0.0;
            mast.extrinsic_error_deg = 0.0;
        }
    }
    let mut sim = SiteSim::new(scenario)?.only(&[REFINED, ACCURATE])?;

    let endpoint = format!("tcp/127.0.0.1:{}", free_port(17461));
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let edge_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let listener = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let calibrations = listener
        .subscribe(&keys::edge(SITE, REFINED, EdgeTopic::Calibration)?)
        .await?;
    let probe = edge_bus
        .publisher::<SensorCalibration>(
            keys::edge(SITE, REFINED, EdgeTopic::Calibration)?,
            Qos::STATE,
        )
        .await?;
    assert!(
        probe.wait_for_subscribers(TIMEOUT).await,
        "listener subscribed"
    );
    let config = HubConfig {
        site: SITE.into(),
        wait_for_subscribers_s: 0.0,
        refine: RefineConfig {
            fixed_sources: vec![REFINED.into()],
            interval_s: 4.0,
            ..RefineConfig::default()
        },
        ..HubConfig::default()
    };
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let hub = FusionHub::new(config, hub_bus.clone());
    let metrics = hub.metrics();
    let hub = tokio::spawn(hub.run(stop_rx));
    let mut publishers = HashMap::new();
    for source in [REFINED, ACCURATE] {
        let p = edge_bus
            .publisher::<CloudFrame>(keys::edge(SITE, source, EdgeTopic::Cloud)?, Qos::BULK)
            .await?;
        assert!(p.wait_for_subscribers(TIMEOUT).await, "hub subscribed");
        publishers.insert(source, (p, 0u64));
    }

    let mut last = None;
    let mut sent = 0u64;
    while let Some(frame) = sim.next_frame() {
        if frame.source == REFINED && frame.stamp_ns < sitetwin_sim::site::stamp_ns(20.0) {
            continue;
        }
        let nominal = frame.site_from_machine * frame.machine_from_sensor_nominal;
        let truth = frame.site_from_machine * frame.machine_from_sensor;
        let Some((publisher, seq)) = publishers.get_mut(frame.source.as_str()) else {
            continue;
        };
        let cloud = CloudFrame::with_cloud(
            SITE,
            &frame.source,
            &format!("{}/lidar", frame.source),
            *seq,
            frame.stamp_ns,
            &frame.cloud,
            CodecSpec::default(),
            Some(nominal),
        )?;
        publisher.put(&cloud).await?;
        *seq += 1;
        sent += 1;
        if frame.source == REFINED {
            last = Some((nominal, truth, frame.cloud));
        }
    }
    let (nominal, truth, cloud) = last.ok_or("the refined mast sent frames")?;

    let sample = tokio::time::timeout(TIMEOUT, calibrations.recv_async())
        .await?
        .map_err(|e| e.to_string())?;
    let published = SensorCalibration::decode(&sample.payload().to_bytes())?;
    let fused = || metrics.snapshot().values().map(|c| c.frames).sum::<u64>();
    assert!(
        wait_until(TIMEOUT, || fused() == sent).await,
        "fused {} of {sent}",
        fused()
    );
    let _ = stop.send(true);
    let report = hub.await??;
    assert_eq!(report.frames, sent, "every frame fused");
    let refinement = report
        .refinements
        .iter()
        .find(|r| r.source == REFINED)
        .ok_or("the mast was refined")?;
    let reported = refinement
        .reported_site_from_sensor
        .ok_or("a reported pose")?;
    let refined = refinement.correction * reported;
    let nominal_error = site_error_m(&nominal, &truth, &cloud);
    let refined_error = site_error_m(&refined, &truth, &cloud);
    let published_error = site_error_m(&published.parent_from_sensor, &truth, &cloud);
    eprintln!(
        "{REFINED}: site error {:.1} mm refined (first publication {:.1} mm, residual {:.1} mm), {:.1} mm \
         nominal; {} accepted, {} refused {:?}",
        refined_error * 1e3,
        published_error * 1e3,
        published.residual_m * 1e3,
        nominal_error * 1e3,
        refinement.accepted,
        refinement.refused,
        refinement.last_refusal
    );
    let (m, rad) = sitetwin_core::registration::refine::pose_change(&truth, &refined);
    let (m0, rad0) = sitetwin_core::registration::refine::pose_change(&truth, &nominal);
    eprintln!(
        "{REFINED}: pose {:.1} mm / {:.3}° from truth refined, {:.1} mm / {:.3}° nominal",
        m * 1e3,
        rad.to_degrees(),
        m0 * 1e3,
        rad0.to_degrees()
    );
    assert_eq!(published.method, "gicp");
    assert_eq!(published.parent, CalibrationParent::Site);
    assert!(nominal_error > 0.05, "nominal error {nominal_error} m");
    assert!(refined_error < 0.025, "refined error {refined_error} m");
    for bus in [listener, edge_bus, hub_bus, router] {
        bus.close().await?;
    }
    Ok(())
}
