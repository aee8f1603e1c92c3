//! `sitetwin demo --foxglove` as Foxglove sees it: a WebSocket client speaking `foxglove.sdk.v1`
//! (tungstenite, JSON control messages, binary message data) joins the grading demo while it runs,
//! subscribes to every channel advertised and reads the messages with the `foxglove.*` protobuf types.
//! Checked: the three channel kinds with their schemas; poses as unit-quaternion transforms from
//! `site`; clouds of finite points in `site`; the map grid at the overview's 0.5 m, georeferenced so
//! that the clouds' points lie on it (its origin and row order right).

mod common;
use common::sitetwin_bin;
use foxglove::messages::{FrameTransform, Grid, PointCloud};
use prost::Message as _;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tungstenite::client::ClientRequestBuilder;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// Kills the demo when the test ends, however it ends.
struct Demo(Child);

impl Drop for Demo {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the grading demo with a Foxglove server on a free port; returns it and the ws:// address.
fn start_demo(out: &std::path::Path) -> Result<(Demo, String), Box<dyn std::error::Error>> {
    let mut child = Command::new(sitetwin_bin())
        .args([
            "demo",
            "--scenario",
            "grading",
            "--listen",
            "tcp/127.0.0.1:0",
        ])
        .args(["--foxglove", "127.0.0.1:0", "--json", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()?;
    let stderr = child.stderr.take().ok_or("no stderr")?;
    let demo = Demo(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(at) = line.find("Foxglove WebSocket on ") {
                let url = line[at + 22..]
                    .split_whitespace()
                    .next()
                    .unwrap_or("")
                    .to_string();
                let _ = tx.send(url);
            }
        }
    });
    let url = rx.recv_timeout(Duration::from_secs(120))?;
    Ok((demo, url))
}

/// A channel the server advertised.
struct Advertised {
    topic: String,
    schema_name: String,
}

#[derive(Default)]
struct Received {
    clouds: Vec<PointCloud>,
    grids: Vec<Grid>,
    transforms: Vec<FrameTransform>,
}

impl Received {
    /// Clouds of at least 100 points (a registered frame can come out empty, and goes out as such).
    fn full_clouds(&self) -> impl DoubleEndedIterator<Item = &PointCloud> {
        self.clouds.iter().filter(|c| c.data.len() >= 16 * 100)
    }

    fn enough(&self) -> bool {
        self.full_clouds().count() >= 3 && self.grids.len() >= 2 && self.transforms.len() >= 5
    }
}

fn read_until_enough(
    ws: &mut WebSocket<MaybeTlsStream<TcpStream>>,
    deadline: Instant,
) -> Result<(HashMap<u64, Advertised>, Received), Box<dyn std::error::Error>> {
    let mut channels: HashMap<u64, Advertised> = HashMap::new();
    let mut by_subscription: HashMap<u32, u64> = HashMap::new();
    let mut got = Received::default();
    while !got.enough() && Instant::now() < deadline {
        let msg = match ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue
            }
            Err(e) => return Err(e.into()),
        };
        match msg {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(&text)?;
                if v["op"] != "advertise" {
                    continue;
                }
                let mut subscriptions = Vec::new();
                for c in v["channels"]
                    .as_array()
                    .ok_or("advertise without channels")?
                {
                    let id = c["id"].as_u64().ok_or("channel without id")?;
                    assert_eq!(c["encoding"], "protobuf", "{c}");
                    assert_eq!(c["schemaEncoding"], "protobuf", "{c}");
                    assert!(c["schema"].as_str().is_some_and(|s| s.len() > 100), "{c}");
                    channels.insert(
                        id,
                        Advertised {
                            topic: c["topic"].as_str().unwrap_or_default().to_string(),
                            schema_name: c["schemaName"].as_str().unwrap_or_default().to_string(),
                        },
                    );
                    let sub = by_subscription.len() as u32 + 1;
                    by_subscription.insert(sub, id);
                    subscriptions.push(json!({"id": sub, "channelId": id}));
                }
                let subscribe = json!({"op": "subscribe", "subscriptions": subscriptions});
                ws.send(Message::text(subscribe.to_string()))?;
            }
            Message::Binary(data) if data.first() == Some(&1) && data.len() >= 13 => {
                let sub = u32::from_le_bytes(data[1..5].try_into()?);
                let payload = &data[13..];
                let channel = by_subscription
                    .get(&sub)
                    .and_then(|id| channels.get(id))
                    .ok_or("message data on an unknown subscription")?;
                match channel.schema_name.as_str() {
                    "foxglove.PointCloud" => got.clouds.push(PointCloud::decode(payload)?),
                    "foxglove.Grid" => got.grids.push(Grid::decode(payload)?),
                    "foxglove.FrameTransform" => {
                        got.transforms.push(FrameTransform::decode(payload)?)
                    }
                    other => return Err(format!("unexpected schema {other}").into()),
                }
            }
            _ => {}
        }
    }
    Ok((channels, got))
}

fn f32s(data: &[u8]) -> Vec<f32> {
    data.chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

#[test]
fn foxglove_sees_the_running_demo_clouds_on_its_map() -> TestResult {
    let dir = tempfile::tempdir()?;
    let (_demo, url) = start_demo(dir.path())?;
    let request = ClientRequestBuilder::new(url.parse()?).with_sub_protocol("foxglove.sdk.v1");
    let (mut ws, response) = tungstenite::connect(request)?;
    assert_eq!(
        response
            .headers()
            .get("sec-websocket-protocol")
            .and_then(|v| v.to_str().ok()),
        Some("foxglove.sdk.v1")
    );
    if let MaybeTlsStream::Plain(tcp) = ws.get_mut() {
        tcp.set_read_timeout(Some(Duration::from_millis(500)))?;
    }
    let (channels, got) = read_until_enough(&mut ws, Instant::now() + Duration::from_secs(180))?;
    let topics: HashMap<&str, &str> = channels
        .values()
        .map(|c| (c.topic.as_str(), c.schema_name.as_str()))
        .collect();
    assert_eq!(
        topics.get("/tf"),
        Some(&"foxglove.FrameTransform"),
        "{topics:?}"
    );
    assert_eq!(
        topics.get("/site/map"),
        Some(&"foxglove.Grid"),
        "{topics:?}"
    );
    assert_eq!(
        topics.get("/site/cloud/excavator1"),
        Some(&"foxglove.PointCloud"),
        "{topics:?}"
    );
    assert!(
        got.enough(),
        "received {} clouds, {} grids, {} transforms",
        got.clouds.len(),
        got.grids.len(),
        got.transforms.len()
    );

    for tf in &got.transforms {
        assert_eq!(
            (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
            ("site", "excavator1")
        );
        let q = tf.rotation.ok_or("no rotation")?;
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        assert!((norm - 1.0).abs() < 1e-6, "{q:?}");
        let t = tf.translation.ok_or("no translation")?;
        assert!(t.x.is_finite() && t.y.is_finite() && t.z.is_finite());
    }

    let grid = got.grids.last().ok_or("no grid")?;
    assert_eq!(grid.frame_id, "site");
    let cell = grid.cell_size.ok_or("no cell size")?;
    assert_eq!((cell.x, cell.y, grid.cell_stride), (0.5, 0.5, 4));
    let cols = grid.column_count as usize;
    let heights = f32s(&grid.data);
    assert_eq!(heights.len() * 4, grid.data.len());
    assert_eq!(heights.len() % cols, 0);
    let rows = heights.len() / cols;
    assert!(
        heights.iter().filter(|h| h.is_finite()).count() >= 100,
        "{rows}x{cols}"
    );
    let origin = grid.pose.and_then(|p| p.position).ok_or("no origin")?;

    // The newest clouds' points lie on the grid: its origin is the south-west corner, row 0 south.
    let (mut on, mut seen) = (0usize, 0usize);
    for cloud in &got.clouds {
        assert_eq!((cloud.frame_id.as_str(), cloud.point_stride), ("site", 16));
        assert_eq!(cloud.data.len() % 16, 0);
    }
    for cloud in got.full_clouds().rev().take(2) {
        assert_eq!((cloud.frame_id.as_str(), cloud.point_stride), ("site", 16));
        let names: Vec<&str> = cloud.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["x", "y", "z", "intensity"]);
        let v = f32s(&cloud.data);
        for p in v.chunks_exact(4) {
            assert!(p[..3].iter().all(|c| c.is_finite()), "{p:?}");
            let col = ((f64::from(p[0]) - origin.x) / cell.x).floor();
            let row = ((f64::from(p[1]) - origin.y) / cell.y).floor();
            if col < 0.0 || row < 0.0 || col as usize >= cols || row as usize >= rows {
                continue;
            }
            let h = heights[row as usize * cols + col as usize];
            if h.is_finite() {
                seen += 1;
                on += usize::from((p[2] - h).abs() <= 0.3);
            }
        }
    }
    eprintln!(
        "{} clouds, {} grids ({rows} x {cols} cells), {} transforms; {on} of {seen} cloud points within 0.3 m of the grid",
        got.clouds.len(),
        got.grids.len(),
        got.transforms.len()
    );
    assert!(seen >= 1000, "only {seen} cloud points over mapped cells");
    assert!(
        on as f64 >= 0.8 * seen as f64,
        "{on} of {seen} cloud points within 0.3 m of the grid"
    );
    Ok(())
}
