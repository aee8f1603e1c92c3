//! Region queries of a running hub over real Zenoh sessions on loopback (a router and three clients): a
//! patch of known heights is fed as a CloudFrame, then cropped at the map's resolution and coarser, an empty
//! area, and malformed queries that get error replies while the hub keeps answering.
//!
//! Tolerance: the edge codec at 1 mm moves a height by at most 0.5 mm (plus f32 rounding), so fused heights
//! are checked to 0.6 mm; aggregates of one query are checked against another's cells to 1e-6 relative.

mod common;
use common::free_port;
use common::wait_until;

use sitetwin_bus::{Bus, Qos, Reply, ZenohConfig};
use sitetwin_core::elevation::SiteRect;
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_fusion_hub::{FusionHub, HubConfig};
use sitetwin_proto::codec::CodecSpec;
use sitetwin_proto::keys::{self, EdgeTopic};
use sitetwin_proto::msg::{
    CloudFrame, Health, LayerData, MapLayer, MapQuery, MapQueryReply, ServiceState,
};
use sitetwin_proto::WireMessage;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

const SITE: &str = "q";
const CELL_M: f64 = 0.05;
const TOL_M: f32 = 0.0006;
const TIMEOUT: Duration = Duration::from_secs(20);

/// The patch: map cells gx ∈ 44..84 (x 2.2–4.2 m, across the tile edge at 3.2 m), gy ∈ 20..60.
fn in_patch(gx: i32, gy: i32) -> bool {
    (44..84).contains(&gx) && (20..60).contains(&gy)
}

/// Known height of map cell (gx, gy), constant over 2 × 2-cell blocks, m.
fn truth(gx: i32, gy: i32) -> f32 {
    0.5 + 0.02 * (gx / 2) as f32 + 0.01 * (gy / 2) as f32
}

/// Every observed cell of a reply: (global cell x, y) → (height, variance, count); NaN where a layer is absent.
fn cells(reply: &MapQueryReply) -> BTreeMap<(i32, i32), (f32, f32, u32)> {
    let mut out = BTreeMap::new();
    for tile in &reply.tiles {
        let f32s = |name| match tile.layer(name) {
            Some(LayerData::F32(v)) => v.clone(),
            _ => Vec::new(),
        };
        let (heights, variances) = (f32s("height_m"), f32s("variance_m2"));
        let Some(LayerData::U32(counts)) = tile.layer("count") else {
            continue;
        };
        for (i, &count) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
            let (x, y) = tile.spec.cell_center_m(tile.key, i);
            let g = |v: f64| (v / tile.spec.cell_size_m).floor() as i32;
            let at = |v: &[f32]| v.get(i).copied().unwrap_or(f32::NAN);
            out.insert((g(x), g(y)), (at(&heights), at(&variances), count));
        }
    }
    out
}

fn query(bbox: SiteRect, layers: &[MapLayer], resolution_m: f64) -> MapQuery {
    MapQuery {
        bbox,
        layers: layers.to_vec(),
        resolution_m,
    }
}

const AREA: SiteRect = SiteRect {
    min_x_m: 3.0,
    min_y_m: 1.5,
    max_x_m: 3.5,
    max_y_m: 2.0,
};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_hub_answers_region_queries_from_its_map_and_refuses_bad_ones(
) -> Result<(), Box<dyn std::error::Error>> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port(17448));
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let hub_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let edge_bus = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let client = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let health = client
        .subscribe(&keys::service_health(SITE, "hub")?)
        .await?;
    let config = HubConfig {
        site: SITE.into(),
        wait_for_subscribers_s: 0.0,
        ..HubConfig::default()
    };
    let hub = FusionHub::new(config, hub_bus.clone());
    let metrics = hub.metrics();
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let task = tokio::spawn(hub.run(stop_rx));

    // One point at the centre of each patch cell, from a sensor 10 m above (2, 2).
    let site_from_sensor = Iso3::translation(2.0, 2.0, 10.0);
    let centre = |g: i32| (f64::from(g) + 0.5) * CELL_M;
    let mut xyz = Vec::new();
    for gy in 20..60 {
        for gx in 44..84 {
            let z = f64::from(truth(gx, gy));
            xyz.push([
                (centre(gx) - 2.0) as f32,
                (centre(gy) - 2.0) as f32,
                (z - 10.0) as f32,
            ]);
        }
    }
    let codec = CodecSpec {
        resolution_m: 0.001,
        ..CodecSpec::default()
    };
    let cloud = PointCloud::from_xyz(xyz);
    let frame = CloudFrame::with_cloud(
        SITE,
        "mast",
        "l",
        0,
        1,
        &cloud,
        codec,
        Some(site_from_sensor),
    )?;
    let edge = edge_bus
        .publisher::<CloudFrame>(keys::edge(SITE, "mast", EdgeTopic::Cloud)?, Qos::BULK)
        .await?;
    // The hub declares its queryable before subscribing to clouds: once it is subscribed, it answers.
    assert!(edge.wait_for_subscribers(TIMEOUT).await, "hub subscribed");
    edge.put(&frame).await?;
    assert!(
        wait_until(TIMEOUT, || metrics.frames("mast") == 1).await,
        "frame fused"
    );

    let key = keys::hub_map_query(SITE)?;
    let ask = |q: MapQuery| {
        let (client, key) = (client.clone(), key.clone());
        async move {
            client
                .get::<MapQuery, MapQueryReply>(&key, &q, TIMEOUT)
                .await
        }
    };
    let one = |replies: Vec<Reply<MapQueryReply>>| match <[_; 1]>::try_from(replies) {
        Ok([Reply::Ok(reply)]) => reply,
        other => panic!("expected one reply, got {other:?}"),
    };

    // At the map's resolution (0 = the hub's): exactly the 10 × 10 cells of the rectangle, across two tiles.
    let layers = [MapLayer::Elevation, MapLayer::Variance, MapLayer::Count];
    let native = one(ask(query(AREA, &layers, 0.0)).await?);
    assert_eq!((native.site.as_str(), native.resolution_m), (SITE, CELL_M));
    assert_eq!(native.tiles.len(), 2, "the rectangle crosses x = 3.2 m");
    for tile in &native.tiles {
        let names: Vec<&str> = tile.layers.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["height_m", "variance_m2", "count"]);
    }
    let fine = cells(&native);
    // Cells whose centres lie in x [3.0, 3.5), y [1.5, 2.0), in the map's key order.
    let expected: Vec<(i32, i32)> = (60..70)
        .flat_map(|gx| (30..40).map(move |gy| (gx, gy)))
        .collect();
    assert_eq!(fine.keys().copied().collect::<Vec<_>>(), expected);
    for (&(gx, gy), &(h, _, count)) in &fine {
        assert!(in_patch(gx, gy));
        assert!((h - truth(gx, gy)).abs() <= TOL_M, "({gx}, {gy}): {h}");
        assert_eq!(count, 1);
    }

    // At 10 cm: 5 × 5 cells, each the inverse-variance mean of its four (equal-height) cells.
    let coarse = one(ask(query(AREA, &layers, 0.1)).await?);
    assert_eq!(coarse.resolution_m, 0.1);
    let blocks = cells(&coarse);
    assert_eq!(blocks.len(), 25);
    for (&(ox, oy), &(h, var, count)) in &blocks {
        let four =
            [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(dx, dy)| fine.get(&(2 * ox + dx, 2 * oy + dy)));
        let weight: f64 = four.iter().flatten().map(|c| 1.0 / f64::from(c.1)).sum();
        assert_eq!(count, 4, "({ox}, {oy})");
        assert!(
            (h - truth(2 * ox, 2 * oy)).abs() <= TOL_M,
            "({ox}, {oy}): {h}"
        );
        assert!(
            (f64::from(var) * weight - 1.0).abs() < 1e-6,
            "variance 1/Σσ⁻²: {var}"
        );
    }

    // An unobserved area: an empty reply, not an error.
    let far = SiteRect {
        min_x_m: 50.0,
        min_y_m: 50.0,
        max_x_m: 60.0,
        max_y_m: 60.0,
    };
    assert!(one(ask(query(far, &[], 0.5)).await?).tiles.is_empty());

    // Malformed queries: each one error reply naming its problem.
    let inverted = SiteRect {
        min_x_m: 4.0,
        ..AREA
    };
    let mut unknown_layer = query(AREA, &[], 0.0).encode();
    unknown_layer.extend([0x22, 6]); // field 4 (layers): "colour"
    unknown_layer.extend(b"colour");
    let bad: [(Vec<u8>, &str); 5] = [
        (vec![0xff, 0x13], "bad map query"),
        (Vec::new(), "without a payload"),
        (query(inverted, &[], 0.0).encode(), "rectangle"),
        (query(AREA, &[], 0.07).encode(), "not a whole multiple"),
        (unknown_layer, "\"colour\""),
    ];
    for (payload, says) in bad {
        let replies = client.get_bytes(&key, payload, TIMEOUT).await?;
        match replies.as_slice() {
            [Err(message)] => assert!(message.contains(says), "{message:?} should say {says:?}"),
            other => panic!("expected one error reply saying {says:?}, got {other:?}"),
        }
    }
    // The hub still answers.
    assert_eq!(cells(&one(ask(query(AREA, &layers, 0.0)).await?)), fine);

    let _ = stop.send(true);
    let report = task.await??;
    assert_eq!(report.frames, 1);
    // The final Health counts the queries: 4 answered, 5 refused.
    let deadline = Instant::now() + TIMEOUT;
    let stopped = loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let sample = tokio::time::timeout(left, health.recv_async())
            .await?
            .map_err(|e| e.to_string())?;
        let h = Health::decode(&sample.payload().to_bytes())?;
        if h.state == ServiceState::Stopped {
            break h;
        }
    };
    let gauge = |name: &str| stopped.gauges.get(name).copied();
    assert_eq!(
        (gauge("map_queries"), gauge("map_query_errors")),
        (Some(4.0), Some(5.0))
    );
    for bus in [client, edge_bus, hub_bus, router] {
        bus.close().await?;
    }
    Ok(())
}
