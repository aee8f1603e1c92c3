//! The JSON mirror over real Zenoh sessions on loopback: a message put on a mirrored prefix arrives again
//! as canonical JSON on its `json/` key (with the JSON encoding), one outside the prefixes does not, and a
//! `get` on the mirror answers the newest JSON of each key.

use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_proto::msg::{GradingSample, Health, ServiceState};
use std::time::Duration;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

fn sample(graded_area_m2: f64) -> GradingSample {
    GradingSample {
        site: "jm".into(),
        design_id: "pad1".into(),
        machine: "excavator1".into(),
        stamp_ns: 1_767_225_600_000_000_001,
        graded_area_m2,
        design_area_m2: 40.0,
        tolerance_m: 0.03,
        productivity_m2_s: 0.1,
        interval_s: 5.0,
        area_gained_m2: 0.5,
        area_lost_m2: 0.0,
        percent_complete: 100.0 * graded_area_m2 / 40.0,
        cut_remaining_m3: 1.5,
        fill_remaining_m3: 0.0,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mirrored_keys_arrive_as_json_and_a_get_answers_the_newest() -> anyhow::Result<()> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let prefix = "sitetwin/v1/jm/analytics/";
    let json_prefix = "sitetwin/v1/jm/json/analytics/";
    let publisher_bus = Bus::open(&ZenohConfig::client_of(&endpoint))
        .await?
        .serving_latest(prefix)
        .await?
        .serving_latest(json_prefix)
        .await?
        .mirroring_json(vec![format!("{prefix}grading/")]);
    let client = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let sub = client.subscribe(&format!("{json_prefix}**")).await?;
    let grading = publisher_bus
        .publisher::<GradingSample>(format!("{prefix}grading/pad1/excavator1"), Qos::STATE)
        .await?;
    let health = publisher_bus
        .publisher::<Health>(format!("{prefix}health"), Qos::HEALTH)
        .await?;
    // The client's subscription has reached the publisher's session (matched by a probe on its key).
    let probe = publisher_bus
        .publisher::<GradingSample>(format!("{json_prefix}grading/pad1/excavator1"), Qos::STATE)
        .await?;
    assert!(probe.wait_for_subscribers(Duration::from_secs(20)).await);
    health
        .put(&Health {
            site: "jm".into(),
            service: "analytics".into(),
            instance: "a".into(),
            stamp_ns: 0,
            state: ServiceState::Running,
            sources: Vec::new(),
            data_stamp_ns: 0,
            gauges: Default::default(),
        })
        .await?;
    grading.put(&sample(10.0)).await?;
    grading.put(&sample(12.5)).await?;

    let mut got = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
    while got.len() < 2 && tokio::time::Instant::now() < deadline {
        if let Ok(Ok(s)) = tokio::time::timeout(Duration::from_millis(200), sub.recv_async()).await
        {
            got.push(s);
        }
    }
    assert_eq!(got.len(), 2, "both grading samples mirrored");
    for s in &got {
        assert_eq!(
            s.key_expr().as_str(),
            format!("{json_prefix}grading/pad1/excavator1")
        );
        assert_eq!(s.encoding(), &zenoh::bytes::Encoding::APPLICATION_JSON);
    }
    let last: serde_json::Value = serde_json::from_slice(&got[1].payload().to_bytes())?;
    assert_eq!(last["graded_area_m2"], 12.5);
    assert_eq!(last["stamp_ns"], "1767225600000000001");
    // Nothing else came: the health key is outside the mirrored prefixes.
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(
        sub.try_recv().ok().flatten().is_none(),
        "health is not mirrored"
    );
    assert_eq!(publisher_bus.json_mirror_counts(), (2, 0));

    // A late joiner's `get` on the mirror: the newest JSON per key.
    let replies = client
        .session()
        .get(format!("{json_prefix}**"))
        .timeout(Duration::from_secs(10))
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut answered = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(s) = reply.result() {
            answered.push(serde_json::from_slice::<serde_json::Value>(
                &s.payload().to_bytes(),
            )?);
        }
    }
    assert_eq!(answered.len(), 1, "{answered:?}");
    assert_eq!(answered[0]["graded_area_m2"], 12.5);
    for bus in [&publisher_bus, &client, &router] {
        bus.close().await?;
    }
    Ok(())
}
