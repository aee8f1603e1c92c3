//! The live ROS 2 source against a publisher that writes exactly what `rmw_zenoh` writes: keys
//! `<domain>/<topic>/<dds type>/<hash>` (Humble's `TypeHashNotSupported` on the clouds and
//! `/tf_static`, a Jazzy `RIHS01_…` hash on the odometry), CDR payloads with their encapsulation
//! header, and the zenoh-ext serialised attachment; `/tf_static` only from a transient-local
//! publisher's cache, as for an agent started after the robot. Real Zenoh sessions on loopback:
//! a router and three clients.

use sitetwin_bus::ZenohConfig;
use sitetwin_edge_agent::source::{InputStats, Ros2LiveSource, Source, SourceFrame};
use sitetwin_edge_agent::{InputConfig, InputKind};
use sitetwin_formats::ros2::{
    Header, Odometry, Point, PointCloud2, Pose, Quaternion, Ros2Message, TFMessage, Transform,
    TransformStamped, Vector3,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

const DOMAIN: u32 = 7;
const T0_NS: i64 = 1_700_000_000_000_000_000;
/// Odometry every 50 ms, moving 2 m/s along x.
const POSE_STEP_NS: i64 = 50_000_000;
const SPEED_M_S: f64 = 2.0;
/// Clouds every 100 ms, each halfway between two poses.
const CLOUD_STEP_NS: i64 = 100_000_000;
const CLOUD_OFFSET_NS: i64 = 25_000_000;
const CLOUDS: i64 = 6;
/// The cloud publisher's sequence numbers: 4 is skipped (one gap).
const CLOUD_SEQ: [i64; 6] = [1, 2, 3, 5, 6, 7];
/// Generous: the test's only clock is this deadline, never a sleep that must be long enough.
const DEADLINE: Duration = Duration::from_secs(60);

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// The attachment as rmw_zenoh's `attachement_data_t::serialize_to_zbytes` writes it, spelled
/// out byte by byte (every length here fits one LEB128 byte).
fn rmw_attachment(seq: i64, stamp_ns: i64, gid: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let string = |out: &mut Vec<u8>, s: &[u8]| {
        out.push(s.len() as u8);
        out.extend_from_slice(s);
    };
    string(&mut out, b"sequence_number");
    out.extend_from_slice(&seq.to_le_bytes());
    string(&mut out, b"source_timestamp");
    out.extend_from_slice(&stamp_ns.to_le_bytes());
    string(&mut out, b"source_gid");
    string(&mut out, gid);
    out
}

fn cloud_stamp(k: i64) -> i64 {
    T0_NS + CLOUD_OFFSET_NS + k * CLOUD_STEP_NS
}

fn cloud_points(k: i64) -> (Vec<[f32; 3]>, Vec<f32>) {
    let k = k as f32;
    (
        vec![[k, 1.0, 2.0], [3.0, k, 0.5], [-1.0, 2.0, k]],
        vec![10.0 + k, 20.0, 30.0],
    )
}

fn odometry(stamp_ns: i64) -> Odometry {
    let mut m = Odometry {
        header: Header::new(stamp_ns, "site"),
        child_frame_id: "base_link".into(),
        ..Odometry::default()
    };
    m.pose.pose = Pose {
        position: Point {
            x: SPEED_M_S * (stamp_ns - T0_NS) as f64 * 1e-9,
            y: 5.0,
            z: 0.0,
        },
        orientation: Quaternion::IDENTITY,
    };
    m
}

/// base_link ← lidar: 0.5 m ahead, 2 m up, turned 90° about z.
fn mount() -> TFMessage {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header::new(T0_NS, "base_link"),
            child_frame_id: "lidar".into(),
            transform: Transform {
                translation: Vector3 {
                    x: 0.5,
                    y: 0.0,
                    z: 2.0,
                },
                rotation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: h,
                    w: h,
                },
            },
        }],
    }
}

fn wait_for_match(publisher: &zenoh::pubsub::Publisher<'_>) {
    let start = Instant::now();
    while !publisher
        .matching_status()
        .wait()
        .map(|s| s.matching())
        .unwrap_or(false)
    {
        assert!(
            start.elapsed() < DEADLINE,
            "no subscriber on {}",
            publisher.key_expr()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn rmw_zenoh_clouds_get_their_interpolated_pose_mount_and_gaps_are_counted() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let router_config = ZenohConfig::router_on(&endpoint)
        .to_zenoh()
        .expect("config");
    let _router = zenoh::open(router_config).wait().expect("router");

    let client_config = ZenohConfig::client_of(&endpoint)
        .to_zenoh()
        .expect("config");
    let robot = zenoh::open(client_config.clone())
        .wait()
        .expect("robot session");
    // Humble's GIDs are 24 bytes, Jazzy's 16.
    let (humble_gid, jazzy_gid) = ([0xa1; 24], [0xb2; 16]);

    // /tf_static went out before the agent started: only rmw_zenoh's transient-local cache (a
    // zenoh-ext AdvancedPublisher's queryable on `<key>/@adv/pub/<zid>/<eid>/_`) still has it.
    let tf_static_key = "7/tf_static/tf2_msgs::msg::dds_::TFMessage_/TypeHashNotSupported";
    let cache_key = format!("{tf_static_key}/@adv/pub/{}/1/_", robot.zid());
    let (asked_tx, asked) = std::sync::mpsc::channel::<String>();
    let _cache = robot
        .declare_queryable(&cache_key)
        .callback(move |query| {
            let reply = query
                .reply(tf_static_key, mount().encode_cdr())
                .attachment(rmw_attachment(1, T0_NS, &humble_gid))
                .wait();
            assert!(reply.is_ok(), "{reply:?}");
            let _ = asked_tx.send(query.key_expr().as_str().to_owned());
        })
        .wait()
        .expect("cache queryable");
    // Known to the router before the source starts (a probe through it gets an answer).
    let probe = zenoh::open(client_config).wait().expect("probe session");
    let start = Instant::now();
    while asked.try_recv().is_err() {
        assert!(start.elapsed() < DEADLINE, "the cache never answered");
        let _ = probe
            .get(format!("{tf_static_key}/@adv/**"))
            .accept_replies(zenoh::query::ReplyKeyExpr::Any)
            .wait()
            .map(|replies| {
                while replies
                    .recv_timeout(Duration::from_millis(100))
                    .is_ok_and(|r| r.is_some())
                {}
            });
    }

    let config = InputConfig {
        kind: InputKind::Ros2,
        points_topic: "/excavator/lidar/points".into(),
        pose_topic: "/excavator/odom".into(),
        site_frame_id: "site".into(),
        base_frame_id: "base_link".into(),
        ros_domain_id: DOMAIN,
        ros_zenoh: ZenohConfig::client_of(&endpoint),
        // Far longer than delivery takes: every cloud waits for the odometry to pass it.
        live_latency_ms: 30_000,
        live_idle_timeout_s: 2.0,
        ..InputConfig::default()
    };
    let mut source = Ros2LiveSource::new(&config).expect("source");
    let stats = Arc::new(InputStats::default());
    let source_stats = Arc::clone(&stats);
    let consumer = std::thread::spawn(move || {
        let mut frames: Vec<SourceFrame> = Vec::new();
        let result = source.produce(&source_stats, &mut |f| {
            frames.push(f);
            true
        });
        (result, frames)
    });

    // The source's own cache query, answered before any cloud goes out.
    // The probe's questions name the type and hash; the source's asks for any, as rmw_zenoh's
    // AdvancedSubscriber would.
    let source_query = "7/tf_static/*/*/@adv/**";
    while asked
        .recv_timeout(DEADLINE)
        .expect("the source asks the /tf_static cache")
        != source_query
    {}

    let jazzy_hash = format!("RIHS01_{}", "3c".repeat(32));
    let points_key =
        "7/excavator/lidar/points/sensor_msgs::msg::dds_::PointCloud2_/TypeHashNotSupported";
    let odom_key = format!("7/excavator/odom/nav_msgs::msg::dds_::Odometry_/{jazzy_hash}");
    let points = robot
        .declare_publisher(points_key)
        .wait()
        .expect("publisher");
    let odom = robot.declare_publisher(odom_key).wait().expect("publisher");
    for p in [&points, &odom] {
        wait_for_match(p);
    }

    let put = |p: &zenoh::pubsub::Publisher<'_>, payload: Vec<u8>, attachment: Vec<u8>| {
        p.put(payload).attachment(attachment).wait().expect("put");
    };
    let mut odom_seq = 0;
    let mut next_pose_ns = T0_NS;
    let mut publish_poses_until = |until_ns: i64| {
        while next_pose_ns <= until_ns {
            odom_seq += 1;
            let attachment = match odom_seq {
                // A garbled attachment: counted, and the pose still used.
                3 => b"\x0fsequence_numbe".to_vec(),
                _ => rmw_attachment(odom_seq, next_pose_ns, &jazzy_gid),
            };
            put(&odom, odometry(next_pose_ns).encode_cdr(), attachment);
            next_pose_ns += POSE_STEP_NS;
        }
    };
    for k in 0..CLOUDS {
        // Each cloud goes out before the pose after its stamp: the source must hold it.
        publish_poses_until(cloud_stamp(k) - CLOUD_OFFSET_NS);
        let (xyz, intensity) = cloud_points(k);
        let msg = PointCloud2::from_xyzi(
            Header::new(cloud_stamp(k), "lidar"),
            &xyz,
            Some(&intensity),
            None,
        )
        .expect("cloud");
        put(
            &points,
            msg.encode_cdr(),
            rmw_attachment(CLOUD_SEQ[k as usize], cloud_stamp(k), &humble_gid),
        );
    }
    // A malformed cloud: a CDR header, then garbage. Counted, not fatal.
    put(
        &points,
        vec![0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f, 1, 2],
        rmw_attachment(8, cloud_stamp(CLOUDS), &humble_gid),
    );
    publish_poses_until(cloud_stamp(CLOUDS));

    let start = Instant::now();
    while !consumer.is_finished() {
        assert!(start.elapsed() < DEADLINE, "the source did not end");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (result, frames) = consumer.join().expect("source thread");
    result.expect("source");

    assert_eq!(frames.len(), CLOUDS as usize, "every cloud, once");
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for (k, frame) in (0..CLOUDS).zip(&frames) {
        let (xyz, intensity) = cloud_points(k);
        assert_eq!(frame.stamp_ns, cloud_stamp(k));
        assert_eq!(frame.frame_id, "lidar");
        assert_eq!(frame.cloud.xyz, xyz, "cloud {k}");
        assert_eq!(frame.cloud.intensity.as_ref(), Some(&intensity));
        let pose = frame.site_from_machine.expect("a pose");
        // Halfway between two odometry samples: interpolated, not held.
        let expected_x = SPEED_M_S * (cloud_stamp(k) - T0_NS) as f64 * 1e-9;
        let t = pose.translation.vector;
        assert!(
            (t.x - expected_x).abs() < 1e-9 && (t.y - 5.0).abs() < 1e-9,
            "cloud {k}: {t:?}, expected x {expected_x}"
        );
        let m = frame.machine_from_sensor;
        assert!((m.translation.vector - nalgebra::Vector3::new(0.5, 0.0, 2.0)).norm() < 1e-12);
        let q = m.rotation.quaternion();
        assert!((q.k - h).abs() < 1e-12 && (q.w - h).abs() < 1e-12, "{q:?}");
    }
    assert_eq!(stats.frames.load(Ordering::Relaxed), CLOUDS as u64);
    assert_eq!(
        stats.seq_gaps.load(Ordering::Relaxed),
        1,
        "sequence number 4"
    );
    assert_eq!(
        stats.decode_errors.load(Ordering::Relaxed),
        2,
        "the garbled attachment and the malformed cloud"
    );
    assert_eq!(stats.frames_without_pose.load(Ordering::Relaxed), 0);
}

#[test]
fn a_silent_robot_does_not_keep_a_stopped_source_running() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let router_config = ZenohConfig::router_on(&endpoint)
        .to_zenoh()
        .expect("config");
    let _router = zenoh::open(router_config).wait().expect("router");
    let config = InputConfig {
        kind: InputKind::Ros2,
        points_topic: "/points".into(),
        ros_zenoh: ZenohConfig::client_of(&endpoint),
        live_idle_timeout_s: 0.0,
        ..InputConfig::default()
    };
    let mut source = Ros2LiveSource::new(&config).expect("source");
    let stop = Arc::new(AtomicBool::new(false));
    source.set_stop_flag(Arc::clone(&stop));
    let stats = Arc::new(InputStats::default());
    let source_stats = Arc::clone(&stats);
    let running = std::thread::spawn(move || source.produce(&source_stats, &mut |_| true));
    stop.store(true, Ordering::Relaxed);
    let start = Instant::now();
    while !running.is_finished() {
        assert!(
            start.elapsed() < DEADLINE,
            "the source ignored its stop flag"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    running.join().expect("source thread").expect("source");
    assert_eq!(stats.frames.load(Ordering::Relaxed), 0);
}
