//! What a put costs when it runs on Tokio's blocking pool (as `Bus` does) against zenoh's put resolved
//! inline on the async worker, on an uncongested loopback link: router, publisher and subscriber
//! sessions in this process, 100-byte and 64 KiB payloads.
//!
//! `cargo run --release --workspace --example put_cost` (prints one line per case; medians of 5 runs).

use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_proto::msg::{Health, ServiceState};
use std::collections::BTreeMap;
use std::time::Instant;
use zenoh::qos::CongestionControl;

fn health(gauges: usize) -> Health {
    Health {
        site: "pc".into(),
        service: "edge".into(),
        instance: "ex1".into(),
        stamp_ns: 0,
        state: ServiceState::Running,
        sources: Vec::new(),
        data_stamp_ns: 0,
        gauges: (0..gauges)
            .map(|i| (format!("g{i:07}"), i as f64))
            .collect::<BTreeMap<_, _>>(),
    }
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = Bus::open(&ZenohConfig::router_on(&endpoint)).await?;
    let publisher = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let subscriber = Bus::open(&ZenohConfig::client_of(&endpoint)).await?;
    let sub = subscriber.subscribe("pc/**").await?;
    tokio::spawn(async move { while sub.recv_async().await.is_ok() {} });
    let typed = publisher
        .publisher::<Health>("pc/typed".into(), Qos::BULK)
        .await?;
    typed
        .wait_for_subscribers(std::time::Duration::from_secs(5))
        .await;
    let raw = publisher
        .session()
        .declare_publisher("pc/raw")
        .congestion_control(CongestionControl::Block)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for (label, gauges, n) in [("100 B", 4, 20_000), ("64 KiB", 3_000, 2_000)] {
        let msg = health(gauges);
        let bytes = sitetwin_proto::WireMessage::encode(&msg);
        let mut pool_us = Vec::new();
        let mut inline_us = Vec::new();
        for _ in 0..5 {
            let t = Instant::now();
            for _ in 0..n {
                typed.put(&msg).await?;
            }
            pool_us.push(t.elapsed().as_secs_f64() * 1e6 / n as f64);
            let t = Instant::now();
            for _ in 0..n {
                raw.put(bytes.clone())
                    .await
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
            }
            inline_us.push(t.elapsed().as_secs_f64() * 1e6 / n as f64);
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (p, i) = (median(&mut pool_us), median(&mut inline_us));
        println!(
            "{label} ({} B encoded): blocking pool {p:.1} µs/put, inline {i:.1} µs/put, ratio {:.2}",
            bytes.len(),
            p / i
        );
    }
    Ok(())
}
