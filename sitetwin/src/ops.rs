//! The operations endpoints of a service process (`--metrics-listen IP:PORT` on `sitetwin edge | hub |
//! analytics`): `GET /metrics`, the service's counters in Prometheus' text exposition format (0.0.4), and
//! `GET /health`, a JSON liveness answer. HTTP/1.1 requests are parsed with `httparse`; each answer closes
//! its connection.

use anyhow::Context as _;
use sitetwin_analytics::AnalyticsMetrics;
use sitetwin_edge_agent::EdgeMetrics;
use sitetwin_fusion_hub::HubMetrics;
use std::fmt::Write as _;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// A metric family's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Only goes up.
    Counter,
    /// Goes up and down.
    Gauge,
}

/// One metric family: its name, help, kind and labelled samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Family {
    /// Name, `sitetwin_<service>_<what>[_total]`.
    pub name: String,
    /// One line of help.
    pub help: &'static str,
    /// Counter or gauge.
    pub kind: Kind,
    /// (labels, value) per sample.
    pub samples: Vec<(Vec<(&'static str, String)>, f64)>,
}

/// A family of one unlabelled or `source`-labelled sample.
fn family(
    name: &str,
    help: &'static str,
    kind: Kind,
    labels: &[(&'static str, &str)],
    v: f64,
) -> Family {
    Family {
        name: name.to_string(),
        help,
        kind,
        samples: vec![(
            labels.iter().map(|(k, v)| (*k, (*v).to_string())).collect(),
            v,
        )],
    }
}

/// `families` in the text exposition format.
pub fn render(families: &[Family]) -> String {
    let mut out = String::new();
    for f in families {
        let kind = match f.kind {
            Kind::Counter => "counter",
            Kind::Gauge => "gauge",
        };
        // Writing to a String cannot fail.
        let _ = writeln!(out, "# HELP {} {}", f.name, f.help);
        let _ = writeln!(out, "# TYPE {} {kind}", f.name);
        for (labels, v) in &f.samples {
            let labels: Vec<String> = labels
                .iter()
                .map(|(k, v)| format!("{k}=\"{}\"", v.replace('\\', "\\\\").replace('"', "\\\"")))
                .collect();
            let labels = match labels.is_empty() {
                true => String::new(),
                false => format!("{{{}}}", labels.join(",")),
            };
            let _ = writeln!(out, "{}{labels} {v}", f.name);
        }
    }
    out
}

/// An edge agent's counters.
pub fn edge_families(source: &str, m: &EdgeMetrics) -> Vec<Family> {
    let l = [("source", source)];
    let c = |name: &str, help: &'static str, v: &std::sync::atomic::AtomicU64| {
        family(
            name,
            help,
            Kind::Counter,
            &l,
            v.load(Ordering::Relaxed) as f64,
        )
    };
    let g = |name: &str, help: &'static str, v: &std::sync::atomic::AtomicU64| {
        family(
            name,
            help,
            Kind::Gauge,
            &l,
            v.load(Ordering::Relaxed) as f64,
        )
    };
    vec![
        c(
            "sitetwin_edge_frames_total",
            "Frames encoded and queued for the hub.",
            &m.frames,
        ),
        c(
            "sitetwin_edge_points_total",
            "Points of the queued frames.",
            &m.points,
        ),
        c(
            "sitetwin_edge_cloud_bytes_total",
            "Encoded bytes of the queued frames.",
            &m.cloud_bytes,
        ),
        c(
            "sitetwin_edge_acked_frames_total",
            "Frames the hub acknowledged.",
            &m.acked_frames,
        ),
        c(
            "sitetwin_edge_resent_frames_total",
            "Frames put again for want of an acknowledgement.",
            &m.resent_frames,
        ),
        c(
            "sitetwin_edge_dropped_frames_total",
            "Frames dropped by the full queue's policy.",
            &m.dropped_frames,
        ),
        c(
            "sitetwin_edge_encode_errors_total",
            "Frames that failed to encode.",
            &m.encode_errors,
        ),
        c(
            "sitetwin_edge_points_in_total",
            "Points the source produced, before any filter.",
            &m.points_in,
        ),
        c(
            "sitetwin_edge_self_filtered_points_total",
            "Points on the machine removed by the self-filter.",
            &m.self_filtered_points,
        ),
        c(
            "sitetwin_edge_self_filter_unposed_frames_total",
            "Frames the self-filter could not pose.",
            &m.self_filter_unposed_frames,
        ),
        c(
            "sitetwin_edge_frames_without_pose_total",
            "Frames published before any pose was known.",
            &m.frames_without_pose,
        ),
        c(
            "sitetwin_edge_deskew_errors_total",
            "Frames that could not be de-skewed.",
            &m.deskew_errors,
        ),
        c(
            "sitetwin_edge_corrupt_queue_records_total",
            "Torn or corrupt queue records skipped.",
            &m.corrupt_records,
        ),
        c(
            "sitetwin_edge_calibrations_refused_total",
            "Calibration messages refused.",
            &m.calibrations_refused,
        ),
        g(
            "sitetwin_edge_queue_frames",
            "Frames waiting for an acknowledgement.",
            &m.queue_frames,
        ),
        g(
            "sitetwin_edge_queue_bytes",
            "Bytes of the frames waiting for an acknowledgement.",
            &m.queue_bytes,
        ),
        g(
            "sitetwin_edge_resend_backoff_ms",
            "The longest resend interval in flight, ms.",
            &m.resend_backoff_ms,
        ),
    ]
}

/// The hub's per-source counters.
pub fn hub_families(m: &HubMetrics) -> Vec<Family> {
    let snapshot = m.snapshot();
    type Get = fn(&sitetwin_fusion_hub::SourceCounters) -> f64;
    let specs: [(&str, &'static str, Kind, Get); 13] = [
        (
            "sitetwin_hub_frames_total",
            "Frames fused.",
            Kind::Counter,
            |c| c.frames as f64,
        ),
        (
            "sitetwin_hub_points_total",
            "Points given to the fusion rules.",
            Kind::Counter,
            |c| c.points as f64,
        ),
        (
            "sitetwin_hub_bytes_total",
            "Encoded bytes received.",
            Kind::Counter,
            |c| c.bytes as f64,
        ),
        (
            "sitetwin_hub_decode_errors_total",
            "Messages that failed to decode.",
            Kind::Counter,
            |c| c.decode_errors as f64,
        ),
        (
            "sitetwin_hub_gaps_total",
            "Frames missing for good by sequence number.",
            Kind::Counter,
            |c| c.gaps as f64,
        ),
        (
            "sitetwin_hub_duplicates_total",
            "Frames received again (resends).",
            Kind::Counter,
            |c| c.duplicates as f64,
        ),
        (
            "sitetwin_hub_unregistered_total",
            "Frames without a site pose.",
            Kind::Counter,
            |c| c.unregistered as f64,
        ),
        (
            "sitetwin_hub_oversized_frames_total",
            "Frames over [admission] max_frame_bytes, refused.",
            Kind::Counter,
            |c| c.oversized as f64,
        ),
        (
            "sitetwin_hub_future_stamps_total",
            "Frames stamped past [admission] max_future_s, refused.",
            Kind::Counter,
            |c| c.future_stamps as f64,
        ),
        (
            "sitetwin_hub_version_mismatches_total",
            "Frames of a schema major version this build does not read, refused.",
            Kind::Counter,
            |c| c.version_mismatches as f64,
        ),
        (
            "sitetwin_hub_non_finite_points_total",
            "Points not finite, left out of the map.",
            Kind::Counter,
            |c| c.non_finite_points as f64,
        ),
        (
            "sitetwin_hub_held_frames",
            "Frames held while their source is registered.",
            Kind::Gauge,
            |c| c.held as f64,
        ),
        (
            "sitetwin_hub_latency_p95_ms",
            "Publish-to-fuse latency, 95th percentile, ms.",
            Kind::Gauge,
            |c| c.latency_ms.quantile(0.95).unwrap_or(0.0),
        ),
    ];
    specs
        .iter()
        .map(|(name, help, kind, get)| Family {
            name: (*name).to_string(),
            help,
            kind: *kind,
            samples: snapshot
                .iter()
                .map(|(source, c)| (vec![("source", source.clone())], get(c)))
                .collect(),
        })
        .collect()
}

/// Analytics' counters.
pub fn analytics_families(m: &AnalyticsMetrics) -> Vec<Family> {
    let c = |name: &str, help: &'static str, v: &std::sync::atomic::AtomicU64| {
        family(
            name,
            help,
            Kind::Counter,
            &[],
            v.load(Ordering::Relaxed) as f64,
        )
    };
    vec![
        c(
            "sitetwin_analytics_tiles_received_total",
            "Map tile messages received.",
            &m.tiles_received,
        ),
        c(
            "sitetwin_analytics_clouds_received_total",
            "Site-frame clouds received.",
            &m.clouds_received,
        ),
        c(
            "sitetwin_analytics_decode_errors_total",
            "Messages that failed to decode.",
            &m.decode_errors,
        ),
        c(
            "sitetwin_analytics_rows_written_total",
            "Rows written to Parquet.",
            &m.rows_written,
        ),
    ]
}

/// What a request gets: status line, content type and body.
fn answer(
    method: Option<&str>,
    path: Option<&str>,
    service: &str,
    started: Instant,
    scrape: &(dyn Fn() -> Vec<Family> + Send + Sync),
) -> (&'static str, &'static str, String) {
    match (method, path) {
        (Some("GET"), Some("/metrics")) => {
            let mut families = scrape();
            families.push(family(
                "sitetwin_uptime_seconds",
                "Seconds since the service started.",
                Kind::Gauge,
                &[("service", service)],
                started.elapsed().as_secs_f64(),
            ));
            ("200 OK", "text/plain; version=0.0.4", render(&families))
        }
        (Some("GET"), Some("/health")) => (
            "200 OK",
            "application/json",
            serde_json::json!({
                "service": service,
                "state": "running",
                "uptime_s": started.elapsed().as_secs_f64(),
            })
            .to_string(),
        ),
        (Some("GET"), _) => (
            "404 Not Found",
            "text/plain",
            "GET /metrics or /health\n".into(),
        ),
        _ => ("405 Method Not Allowed", "text/plain", "GET only\n".into()),
    }
}

async fn handle(
    mut stream: tokio::net::TcpStream,
    service: &'static str,
    started: Instant,
    scrape: Arc<dyn Fn() -> Vec<Family> + Send + Sync>,
) -> std::io::Result<()> {
    let mut buf = vec![0u8; 8192];
    let mut len = 0;
    let (status, kind, body) = loop {
        let n = stream.read(&mut buf[len..]).await?;
        len += n;
        let mut headers = [httparse::EMPTY_HEADER; 32];
        let mut req = httparse::Request::new(&mut headers);
        match req.parse(&buf[..len]) {
            Ok(httparse::Status::Complete(_)) => {
                break answer(req.method, req.path, service, started, scrape.as_ref())
            }
            Ok(httparse::Status::Partial) if n > 0 && len < buf.len() => continue,
            _ => break ("400 Bad Request", "text/plain", "bad request\n".into()),
        }
    };
    let head = format!(
        "HTTP/1.1 {status}\r\ncontent-type: {kind}\r\ncontent-length: {}\r\nconnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).await?;
    stream.write_all(body.as_bytes()).await?;
    stream.shutdown().await
}

/// Serves `/metrics` (from `scrape`) and `/health` for `service` on `addr` until the process ends; the
/// bound address (port 0 picks one, printed).
pub async fn serve(
    addr: SocketAddr,
    service: &'static str,
    scrape: Arc<dyn Fn() -> Vec<Family> + Send + Sync>,
) -> anyhow::Result<SocketAddr> {
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .with_context(|| format!("--metrics-listen {addr}"))?;
    let bound = listener.local_addr()?;
    eprintln!("{service}: metrics on http://{bound}/metrics, health on http://{bound}/health");
    let started = Instant::now();
    tokio::spawn(async move {
        loop {
            let Ok((stream, _)) = listener.accept().await else {
                continue;
            };
            let scrape = Arc::clone(&scrape);
            tokio::spawn(async move {
                if let Err(e) = handle(stream, service, started, scrape).await {
                    tracing::debug!("metrics request: {e}");
                }
            });
        }
    });
    Ok(bound)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn families_render_as_the_text_exposition_format() {
        let text = render(&[Family {
            name: "sitetwin_hub_frames_total".into(),
            help: "Frames fused.",
            kind: Kind::Counter,
            samples: vec![
                (vec![("source", "mast\"1".into())], 3.0),
                (vec![("source", "excavator1".into())], 12.0),
            ],
        }]);
        assert_eq!(
            text,
            "# HELP sitetwin_hub_frames_total Frames fused.\n# TYPE sitetwin_hub_frames_total counter\n\
             sitetwin_hub_frames_total{source=\"mast\\\"1\"} 3\nsitetwin_hub_frames_total{source=\"excavator1\"} 12\n"
        );
    }

    #[tokio::test]
    async fn metrics_health_and_everything_else_answer_over_http() -> anyhow::Result<()> {
        let m = Arc::new(AnalyticsMetrics::default());
        m.rows_written.store(42, Ordering::Relaxed);
        let scrape = {
            let m = Arc::clone(&m);
            Arc::new(move || analytics_families(&m)) as Arc<dyn Fn() -> Vec<Family> + Send + Sync>
        };
        let addr = serve("127.0.0.1:0".parse()?, "analytics", scrape).await?;
        let get = |path: &'static str| async move {
            let mut s = tokio::net::TcpStream::connect(addr).await?;
            s.write_all(format!("GET {path} HTTP/1.1\r\nhost: x\r\n\r\n").as_bytes())
                .await?;
            let mut text = String::new();
            s.read_to_string(&mut text).await?;
            anyhow::Ok(text)
        };
        let metrics = get("/metrics").await?;
        assert!(metrics.starts_with("HTTP/1.1 200 OK"), "{metrics}");
        assert!(
            metrics.contains("\nsitetwin_analytics_rows_written_total 42\n"),
            "{metrics}"
        );
        let health = get("/health").await?;
        assert!(health.contains("\"state\":\"running\""), "{health}");
        assert!(get("/nothing").await?.starts_with("HTTP/1.1 404"));
        Ok(())
    }
}
