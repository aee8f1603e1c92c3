//! A put that waits for a congested link must not park the async worker it was called from: in one
//! process, that worker is also what runs the consumers whose progress would make room (the deadlock of
//! a long `sitetwin replay` with seven edge agents on a two-core machine).
//!
//! A router and two client sessions on loopback; the subscriber never reads its queue, so the link backs
//! up to the publisher and its `Block` puts stall. The runtime has one worker: before puts moved to the
//! blocking pool, the stalled put held it and a ticker spawned beside it stopped.

use sitetwin_bus::{Bus, Qos, ZenohConfig};
use sitetwin_proto::msg::{Health, ServiceState};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// A large message: 4 000 gauges, ≈ 100 kB encoded.
fn big_health() -> Health {
    Health {
        site: "bp".into(),
        service: "edge".into(),
        instance: "ex1".into(),
        stamp_ns: 0,
        state: ServiceState::Running,
        sources: Vec::new(),
        data_stamp_ns: 0,
        gauges: (0..4000)
            .map(|i| (format!("gauge_{i:06}_{}", "x".repeat(8)), i as f64))
            .collect::<BTreeMap<_, _>>(),
    }
}

#[test]
fn a_put_stalled_by_a_full_link_leaves_the_async_worker_free() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("a runtime");
    let puts = Arc::new(AtomicU64::new(0));
    let ticks = Arc::new(AtomicU64::new(0));
    let (stalled_for, ticks_while_stalled) = runtime.block_on(async {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let _router = Bus::open(&ZenohConfig::router_on(&endpoint))
            .await
            .expect("router");
        let publisher = Bus::open(&ZenohConfig::client_of(&endpoint))
            .await
            .expect("publisher session");
        let subscriber = Bus::open(&ZenohConfig::client_of(&endpoint))
            .await
            .expect("subscriber session");
        // Never read: once its queue is full the subscriber's link stops, then the router's, then ours.
        let _never_read = subscriber.subscribe("bp/big").await.expect("subscribe");
        let typed = publisher
            .publisher::<Health>("bp/big".into(), Qos::BULK)
            .await
            .expect("publisher");
        assert!(typed.wait_for_subscribers(Duration::from_secs(10)).await);

        let put_count = Arc::clone(&puts);
        tokio::spawn(async move {
            let msg = big_health();
            loop {
                if typed.put(&msg).await.is_err() {
                    break;
                }
                put_count.fetch_add(1, Ordering::Relaxed);
            }
        });
        let tick_count = Arc::clone(&ticks);
        tokio::spawn(async move {
            loop {
                tokio::time::sleep(Duration::from_millis(10)).await;
                tick_count.fetch_add(1, Ordering::Relaxed);
            }
        });

        // Wait (on this thread, not the worker) until the puts have stalled for a second.
        let started = Instant::now();
        let mut last = (puts.load(Ordering::Relaxed), Instant::now());
        let mut ticks_at_stall = None;
        while started.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(50));
            let now = puts.load(Ordering::Relaxed);
            if now != last.0 {
                last = (now, Instant::now());
                ticks_at_stall = None;
            } else if now > 0 {
                let at = *ticks_at_stall.get_or_insert(ticks.load(Ordering::Relaxed));
                if last.1.elapsed() >= Duration::from_secs(2) {
                    return (last.1.elapsed(), ticks.load(Ordering::Relaxed) - at);
                }
            }
        }
        (Duration::ZERO, 0)
    });
    runtime.shutdown_background();
    assert!(
        stalled_for >= Duration::from_secs(2),
        "the link never backed up: {} puts went through in 60 s",
        puts.load(Ordering::Relaxed)
    );
    // 10 ms ticks over the last ≈ 1.95 s of the stall: ≈ 190 on an idle machine; a parked worker gives 0.
    assert!(
        ticks_while_stalled >= 20,
        "the ticker beside the stalled put ran {ticks_while_stalled} times in {stalled_for:?}"
    );
}
