//! The security profiles of deploy/security/ as shipped, with real sessions: `sitetwin router --config
//! <profile>/router.json5` in a folder holding `sitetwin certs`' test CA, and clients built from the
//! profile's client files (their certificate paths rebased onto that folder).
//!
//! - `site`: TLS and user/password. A client without a password, with a wrong one, or over plain TCP
//!   does not connect; one with the profile's credentials does and its data flows.
//! - `hardened`: mutual TLS and access control by certificate common name. A third party reads
//!   analytics, but its puts on edge or analytics keys reach no subscriber; an edge publishes its own
//!   keys and not another source's; a certificate from another CA and an expired one are refused.

use sitetwin_tests::{free_port, Service};
use std::path::{Path, PathBuf};
use std::time::Duration;
use zenoh::Wait;

const SITE_KEYS: &str = "sitetwin/v1/demo";

fn profile(name: &str, file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/security")
        .join(name)
        .join(file)
}

/// `sitetwin certs` into `dir/certs`: the CA, the router, the devices the profiles name, an expired
/// `excavator1`; and a second CA's `excavator1` in `dir/other`.
fn certificates(dir: &Path) -> anyhow::Result<()> {
    let bin = sitetwin_tests::sitetwin_bin()?;
    let certs = dir.join("certs").display().to_string();
    let mut args = vec!["certs", "--out", &certs];
    for d in ["hub", "analytics", "excavator1", "mast1", "thirdparty"] {
        args.extend(["--device", d]);
    }
    args.extend(["--expired", "excavator1"]);
    let ok = std::process::Command::new(&bin).args(&args).status()?;
    anyhow::ensure!(ok.success(), "sitetwin certs failed");
    let other = dir.join("other").display().to_string();
    let ok = std::process::Command::new(&bin)
        .args([
            "certs",
            "--out",
            &other,
            "--device",
            "excavator1",
            "--ca-name",
            "another CA",
        ])
        .status()?;
    anyhow::ensure!(ok.success(), "sitetwin certs (other CA) failed");
    Ok(())
}

/// The router of `profile_name` listening on a free TLS port, run in `dir` (where its relative paths
/// point); its endpoint once it accepts connections.
fn router(dir: &Path, profile_name: &str) -> anyhow::Result<(Service, String)> {
    let port = free_port()?;
    let endpoint = format!("tls/127.0.0.1:{port}");
    let config = profile(profile_name, "router.json5").display().to_string();
    let listen = format!("tls/127.0.0.1:{port}");
    let service = Service::start_in(
        "router",
        dir,
        dir,
        &["router", "--config", &config, "--listen", &listen],
    )?;
    sitetwin_tests::wait_for("the router's port", Duration::from_secs(20), || {
        std::net::TcpStream::connect(("127.0.0.1", port)).ok()
    })?;
    Ok((service, endpoint))
}

/// A client config from a profile's client file, its certificate paths taken from `certs` (file names
/// as the profile gives them; `swap` replaces a file name, e.g. to present another certificate),
/// connecting to `endpoint` and failing fast instead of retrying.
fn client(file: &Path, certs: &Path, endpoint: &str, swap: &[(&str, &str)]) -> zenoh::Config {
    let mut config =
        zenoh::Config::from_file(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    for key in [
        "root_ca_certificate",
        "connect_certificate",
        "connect_private_key",
    ] {
        let path = format!("transport/link/tls/{key}");
        let Ok(value) = config.get_json(&path) else {
            continue;
        };
        let Ok(name) = serde_json_str(&value) else {
            continue;
        };
        let base = Path::new(&name)
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        let base = swap
            .iter()
            .find(|(from, _)| *from == base)
            .map_or(base.clone(), |(_, to)| to.to_string());
        let abs = certs.join(base).display().to_string();
        config
            .insert_json5(&path, &format!("{abs:?}"))
            .unwrap_or_else(|e| panic!("{path}: {e}"));
    }
    for (key, value) in [
        ("connect/endpoints", format!("[{endpoint:?}]")),
        ("connect/timeout_ms", "3000".to_string()),
        ("connect/exit_on_failure", "true".to_string()),
    ] {
        config
            .insert_json5(key, &value)
            .unwrap_or_else(|e| panic!("{key}: {e}"));
    }
    config
}

/// The string inside a JSON string literal.
fn serde_json_str(json: &str) -> Result<String, ()> {
    let t = json.trim();
    (t.len() >= 2 && t.starts_with('"') && t.ends_with('"'))
        .then(|| t[1..t.len() - 1].to_string())
        .filter(|s| s != "null")
        .ok_or(())
}

fn open(config: zenoh::Config) -> Option<zenoh::Session> {
    zenoh::open(config)
        .wait()
        .map_err(|e| eprintln!("no session: {e}"))
        .ok()
}

/// What a subscriber on `key` of `session` received within `wait` after `act` ran.
fn received(
    session: &zenoh::Session,
    key: &str,
    wait: Duration,
    act: impl FnOnce(),
) -> Vec<String> {
    let sub = session.declare_subscriber(key).wait().expect("subscribe");
    // Declarations reach the router and the publishers' sessions before the data does.
    std::thread::sleep(Duration::from_millis(500));
    act();
    std::thread::sleep(wait);
    let mut got = Vec::new();
    while let Ok(Some(s)) = sub.try_recv() {
        got.push(s.key_expr().as_str().to_string());
    }
    got
}

#[test]
fn the_site_profile_admits_only_tls_clients_with_a_password() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    certificates(dir.path())?;
    std::fs::copy(
        profile("site", "credentials.txt"),
        dir.path().join("credentials.txt"),
    )?;
    let (_router, endpoint) = router(dir.path(), "site")?;
    let certs = dir.path().join("certs");
    let hub = open(client(
        &profile("site", "hub.json5"),
        &certs,
        &endpoint,
        &[],
    ))
    .expect("the hub's credentials connect");
    let edge = open(client(
        &profile("site", "edge.json5"),
        &certs,
        &endpoint,
        &[],
    ))
    .expect("the edge's credentials connect");
    let key = format!("{SITE_KEYS}/edge/excavator1/pose");
    let got = received(
        &hub,
        &format!("{SITE_KEYS}/edge/**"),
        Duration::from_millis(500),
        || {
            edge.put(&key, "pose").wait().expect("put");
        },
    );
    assert_eq!(
        got,
        vec![key.clone()],
        "data flows between authenticated clients"
    );

    // No password, a wrong one, plain TCP: no session.
    let mut none = client(&profile("site", "edge.json5"), &certs, &endpoint, &[]);
    none.insert_json5("transport/auth/usrpwd/user", "null").ok();
    none.insert_json5("transport/auth/usrpwd/password", "null")
        .ok();
    assert!(
        open(none).is_none(),
        "a client without credentials connected"
    );
    let mut wrong = client(&profile("site", "edge.json5"), &certs, &endpoint, &[]);
    wrong
        .insert_json5("transport/auth/usrpwd/password", "\"guess\"")
        .expect("password");
    assert!(open(wrong).is_none(), "a wrong password connected");
    let port = endpoint.rsplit(':').next().unwrap_or_default();
    let mut plain = zenoh::Config::default();
    plain.insert_json5("mode", "\"client\"").expect("mode");
    plain
        .insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .expect("endpoints");
    plain
        .insert_json5("connect/timeout_ms", "3000")
        .expect("timeout");
    assert!(open(plain).is_none(), "plain TCP connected to a TLS router");
    Ok(())
}

#[test]
fn the_hardened_profile_gives_each_certificate_its_own_keys_only() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    certificates(dir.path())?;
    let (_router, endpoint) = router(dir.path(), "hardened")?;
    let certs = dir.path().join("certs");
    let session = |device: &str| {
        open(client(
            &profile("hardened", &format!("{device}.json5")),
            &certs,
            &endpoint,
            &[],
        ))
        .unwrap_or_else(|| panic!("{device}'s certificate does not connect"))
    };
    let (hub, analytics, edge, reader) = (
        session("hub"),
        session("analytics"),
        session("excavator1"),
        session("thirdparty"),
    );
    let wait = Duration::from_millis(700);

    // An edge publishes under its own source, not under another's.
    let own = format!("{SITE_KEYS}/edge/excavator1/cloud");
    let other = format!("{SITE_KEYS}/edge/mast1/cloud");
    let got = received(&hub, &format!("{SITE_KEYS}/edge/**"), wait, || {
        edge.put(&own, "mine").wait().expect("put");
        edge.put(&other, "forged").wait().expect("put");
    });
    assert_eq!(
        got,
        vec![own.clone()],
        "the hub hears excavator1 only as itself"
    );

    // The third party reads analytics and the map; its puts there, or on edge keys, reach nobody.
    let sample = format!("{SITE_KEYS}/analytics/grading/pad1/excavator1");
    let got = received(&reader, &format!("{SITE_KEYS}/analytics/**"), wait, || {
        analytics.put(&sample, "graded").wait().expect("put");
    });
    assert_eq!(got, vec![sample.clone()], "the third party reads analytics");
    let reader2 = session("thirdparty");
    let forged = format!("{SITE_KEYS}/analytics/grading/pad1/forged");
    let got = received(&reader2, &format!("{SITE_KEYS}/analytics/**"), wait, || {
        reader.put(&forged, "fake").wait().expect("put");
    });
    assert!(
        got.is_empty(),
        "a third party's analytics put arrived: {got:?}"
    );
    let got = received(&hub, &format!("{SITE_KEYS}/edge/**"), wait, || {
        reader.put(&own, "fake cloud").wait().expect("put");
    });
    assert!(got.is_empty(), "a third party's edge put arrived: {got:?}");
    // Nor does it read what is not its own: the edges' raw clouds.
    let got = received(&reader, &format!("{SITE_KEYS}/edge/**"), wait, || {
        edge.put(&own, "cloud").wait().expect("put");
    });
    assert!(
        got.is_empty(),
        "the third party read an edge's cloud: {got:?}"
    );
    // Its queries on the map are answered by the hub's queryable.
    let map_query = format!("{SITE_KEYS}/hub/map/query");
    let _queryable = hub
        .declare_queryable(&map_query)
        .callback(|q| {
            let key = q.key_expr().clone();
            let _ = q.reply(key, "tiles").wait();
        })
        .wait()
        .expect("queryable");
    std::thread::sleep(Duration::from_millis(500));
    let replies: Vec<_> = reader
        .get(&map_query)
        .wait()
        .expect("get")
        .iter()
        .filter_map(|r| r.into_result().ok())
        .collect();
    assert_eq!(replies.len(), 1, "the third party's map query was answered");

    // Certificates from another CA, or expired, get no session; no certificate gets none either.
    let foreign = client(
        &profile("hardened", "excavator1.json5"),
        &dir.path().join("other"),
        &endpoint,
        &[("ca.pem", "../certs/ca.pem")],
    );
    assert!(
        open(foreign).is_none(),
        "another CA's certificate connected"
    );
    let expired = client(
        &profile("hardened", "excavator1.json5"),
        &certs,
        &endpoint,
        &[
            ("excavator1.pem", "excavator1.expired.pem"),
            ("excavator1.key", "excavator1.expired.key"),
        ],
    );
    assert!(open(expired).is_none(), "an expired certificate connected");
    let anonymous = client(&profile("site", "reader.json5"), &certs, &endpoint, &[]);
    assert!(
        open(anonymous).is_none(),
        "a client without a certificate connected"
    );
    Ok(())
}
