//! Notifications against real servers on loopback, run from the test venv: aiosmtpd receives the e-mails
//! (`tests/python/smtp_sink.py`), and an http.server that checks Standard Webhooks signatures with its own
//! HMAC code receives the webhooks (`tests/python/webhook_sink.py`). No timing is asserted; the timeouts
//! only keep a broken run from hanging.

use sitetwin_analytics::notify::{
    Notice, NotificationRow, Notifier, NotifyConfig, Secret, SmtpConfig, SmtpSecurity,
    WebhookConfig,
};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const SECRET: &str = "whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw";
const OTHER_SECRET: &str = "whsec_c2l0ZXR3aW4tbm90LXRoZS1yZWNlaXZlcnMta2V5";
const S: i64 = 1_000_000_000;
const T0: i64 = 1_766_000_000 * S;
const HANG: Duration = Duration::from_secs(120);

/// The test venv's Python (`$SITETWIN_VENV`, default `~/.cache/sitetwin/venv`); panics with what to run.
fn venv_python() -> PathBuf {
    let venv = std::env::var_os("SITETWIN_VENV").map_or_else(
        || Path::new(&std::env::var_os("HOME").unwrap_or_default()).join(".cache/sitetwin/venv"),
        PathBuf::from,
    );
    let python = venv.join("bin/python");
    assert!(
        python.exists(),
        "{} missing: run scripts/test, which installs tests/python/requirements.txt there",
        python.display()
    );
    python
}

/// A sink process, its port and the JSON-lines file it writes; stopped (stdin closed, killed) on drop.
struct Sink {
    child: Child,
    port: u16,
    records: PathBuf,
    _dir: tempfile::TempDir,
}

impl Sink {
    fn start(script: &str, args: &[&str]) -> Self {
        let dir = tempfile::tempdir().expect("temporary directory");
        let records = dir.path().join("records.jsonl");
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/python")
            .join(script);
        let mut child = Command::new(venv_python())
            .arg(&path)
            .arg(&records)
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot run {script}: {e}"));
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = BufReader::new(stdout).read_line(&mut line);
            let _ = tx.send(line);
        });
        let line = rx.recv_timeout(HANG).unwrap_or_default();
        let ready: serde_json::Value = serde_json::from_str(&line)
            .unwrap_or_else(|e| panic!("{script} did not print its port ({e}): {line:?}"));
        let port = ready["port"].as_u64().and_then(|p| u16::try_from(p).ok());
        Self {
            child,
            port: port.unwrap_or_else(|| panic!("{script} printed {line:?}")),
            records,
            _dir: dir,
        }
    }

    fn records(&self) -> Vec<serde_json::Value> {
        let text = std::fs::read_to_string(&self.records).unwrap_or_default();
        text.lines()
            .map(|l| serde_json::from_str(l).expect("a JSON line"))
            .collect()
    }
}

impl Drop for Sink {
    fn drop(&mut self) {
        drop(self.child.stdin.take());
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn notice(column: &str, status: &str, scan_ns: i64) -> Notice {
    Notice {
        site: "demo".into(),
        column_id: column.into(),
        global_id: format!("guid-{column}"),
        status: status.into(),
        previous_status: Some("on_schedule".into()),
        scan_ns,
        arrived_ns: scan_ns,
        subject: format!("Column {column} is {status} — level 2"),
        body: format!(
            "Column {column} is {status}.\nHeight 1.20 m of 3.00 m; plan: 80 %.\nGrüße, sitetwin"
        ),
        details: serde_json::json!({"height_m": 1.2, "planned_percent": 80.0}),
    }
}

fn fast_retries() -> NotifyConfig {
    NotifyConfig {
        max_attempts: 5,
        backoff_initial_s: 0.05,
        backoff_max_s: 0.2,
        timeout_s: 30.0,
        ..NotifyConfig::default()
    }
}

fn webhook(port: u16, secret: &str) -> WebhookConfig {
    WebhookConfig {
        name: "site-office".into(),
        url: format!("http://127.0.0.1:{port}/hooks/sitetwin"),
        secret: Some(Secret(secret.into())),
        secret_env: None,
    }
}

async fn deliver(config: NotifyConfig, notices: Vec<Notice>) -> Vec<NotificationRow> {
    let mut notifier = Notifier::start(config).expect("notifier starts");
    for n in notices {
        notifier.notify(n);
    }
    let mut rows = tokio::time::timeout(HANG, notifier.finish())
        .await
        .expect("deliveries end");
    rows.sort_by_key(|r| r.time_ns);
    rows
}

#[tokio::test]
async fn two_notices_arrive_as_two_mails_to_every_recipient() {
    let sink = Sink::start("smtp_sink.py", &[]);
    let smtp = SmtpConfig {
        host: "127.0.0.1".into(),
        port: Some(sink.port),
        security: SmtpSecurity::Plain,
        username: None,
        password: None,
        password_env: None,
        from: "Site Twin <twin@example.com>".into(),
        to: vec!["pm@example.com".into(), "Lead <lead@example.com>".into()],
    };
    let config = NotifyConfig {
        smtp: Some(smtp),
        ..fast_retries()
    };
    let sent = vec![notice("C-1", "behind", T0), notice("C-2", "ahead", T0 + S)];
    let rows = deliver(config, sent.clone()).await;
    assert_eq!(rows.len(), 2, "{rows:?}");
    for row in &rows {
        assert!(row.delivered && row.error.is_none(), "{row:?}");
        assert_eq!(
            (row.channel, row.recipient.as_str()),
            ("email", "pm@example.com, lead@example.com")
        );
        assert!(row.latency_s >= 0.0);
    }
    let mut mails = sink.records();
    mails.sort_by_key(|m| m["subject"].as_str().map(str::to_string));
    assert_eq!(mails.len(), 2, "{mails:?}");
    for (mail, notice) in mails.iter().zip(&sent) {
        assert_eq!(mail["subject"], notice.subject.as_str());
        let body = mail["body"]
            .as_str()
            .unwrap_or_default()
            .replace("\r\n", "\n");
        assert_eq!(body.trim_end(), notice.body);
        assert_eq!(mail["from"], "twin@example.com");
        assert_eq!(
            mail["to"],
            serde_json::json!(["pm@example.com", "lead@example.com"])
        );
    }
}

#[tokio::test]
async fn a_failing_webhook_is_retried_and_every_try_is_signed_with_one_message_id() {
    let sink = Sink::start("webhook_sink.py", &[SECRET, "2"]);
    let config = NotifyConfig {
        webhooks: vec![webhook(sink.port, SECRET)],
        ..fast_retries()
    };
    let rows = deliver(config, vec![notice("C-3", "behind", T0)]).await;
    assert_eq!(rows.len(), 1, "{rows:?}");
    let row = &rows[0];
    assert_eq!(
        (row.channel, row.recipient.as_str()),
        ("webhook", "site-office")
    );
    assert_eq!(
        (row.delivered, row.attempts, row.error.as_deref()),
        (true, 3, None)
    );
    let requests = sink.records();
    let statuses: Vec<_> = requests.iter().map(|r| r["status"].as_u64()).collect();
    assert_eq!(statuses, [Some(500), Some(500), Some(204)]);
    assert!(
        requests.iter().all(|r| r["verified"] == true),
        "{requests:?}"
    );
    assert!(
        requests.iter().all(|r| r["id"] == requests[0]["id"]),
        "{requests:?}"
    );
    let payload = &requests[2]["payload"];
    assert_eq!(payload["type"], "column.status_changed");
    assert_eq!(payload["data"]["column_id"], "C-3");
    assert_eq!(payload["data"]["status"], "behind");
    assert_eq!(payload["data"]["details"]["planned_percent"], 80.0);
}

#[tokio::test]
async fn a_webhook_signed_with_the_wrong_secret_is_rejected_and_not_retried() {
    let sink = Sink::start("webhook_sink.py", &[SECRET]);
    let config = NotifyConfig {
        webhooks: vec![webhook(sink.port, OTHER_SECRET)],
        ..fast_retries()
    };
    let rows = deliver(config, vec![notice("C-4", "ahead", T0)]).await;
    assert_eq!(rows.len(), 1, "{rows:?}");
    let row = &rows[0];
    assert_eq!((row.delivered, row.attempts), (false, 1), "{row:?}");
    assert!(
        row.error.as_deref().is_some_and(|e| e.contains("401")),
        "{row:?}"
    );
    assert!(row.latency_s.is_nan());
    let requests = sink.records();
    assert_eq!(requests.len(), 1);
    assert_eq!(
        (&requests[0]["verified"], &requests[0]["status"]),
        (&false.into(), &401.into())
    );
}

#[tokio::test]
async fn the_same_column_and_status_within_the_window_is_sent_once() {
    let sink = Sink::start("webhook_sink.py", &[SECRET]);
    let config = NotifyConfig {
        webhooks: vec![webhook(sink.port, SECRET)],
        ..fast_retries()
    };
    let notices = vec![
        notice("C-5", "behind", T0),
        notice("C-5", "behind", T0 + S),
        notice("C-5", "on_schedule", T0 + 2 * S),
        notice("C-5", "behind", T0 + 3 * S),
        notice("C-5", "ahead", T0 + 4 * S),
    ];
    let rows = deliver(config, notices).await;
    let statuses: Vec<&str> = rows.iter().map(|r| r.status.as_str()).collect();
    assert_eq!(statuses, ["behind", "ahead"]);
    assert!(rows.iter().all(|r| r.delivered));
    let requests = sink.records();
    let mut received: Vec<_> = requests
        .iter()
        .map(|r| r["payload"]["data"]["status"].clone())
        .collect();
    received.sort_by_key(|s| s.to_string());
    assert_eq!(received, ["ahead", "behind"]);
    assert_ne!(requests[0]["id"], requests[1]["id"]);
    // The rows are an archived table like the others.
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut archive =
        sitetwin_analytics::archive::Archive::open(dir.path(), "demo").expect("archive");
    let files = archive.write(&rows).expect("rows written");
    assert!(files[0]
        .to_string_lossy()
        .contains("notifications/site=demo/date="));
}
