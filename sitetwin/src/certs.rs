//! `sitetwin certs`: a test CA and device certificates for the `site` and `hardened` security profiles
//! (`deploy/security/`), generated with rcgen (the rustls project's certificate generator; no openssl CLI).
//!
//! Writes `<out>/ca.pem` (and `ca.key`), the router's `router.pem`/`router.key` (subject alternative
//! names `localhost` and `127.0.0.1` by default, `--router-name` adds others) and, per `--device NAME`,
//! `NAME.pem`/`NAME.key` with common name `NAME` — the subject the hardened profile's access control
//! matches (`hub`, `analytics`, an edge's source name, a third party's name). `--expired NAME` writes
//! `NAME.expired.pem`/`.key`, common name `NAME`, whose validity ended in 2021, for tests and drills.

use anyhow::Context as _;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use std::path::{Path, PathBuf};

/// Arguments of `sitetwin certs`.
#[derive(Debug, clap::Args)]
pub struct CertsArgs {
    /// Where the PEM files go (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// A device certificate with this common name (repeatable): `hub`, `analytics`, an edge's source,
    /// a third party.
    #[arg(long)]
    pub device: Vec<String>,
    /// A device certificate that expired in 2021 (repeatable).
    #[arg(long)]
    pub expired: Vec<String>,
    /// The router's names besides `localhost` and `127.0.0.1` (repeatable; a DNS name or an IP).
    #[arg(long)]
    pub router_name: Vec<String>,
    /// The CA's common name.
    #[arg(long, default_value = "sitetwin site CA")]
    pub ca_name: String,
    /// Days the certificates stay valid.
    #[arg(long, default_value_t = 365)]
    pub days: u32,
}

fn write(dir: &Path, name: &str, text: &str) -> anyhow::Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

/// The params of a leaf certificate for `names` with common name `cn`, valid `days` from now (or over
/// 2020–2021 when `expired`).
fn leaf(
    cn: &str,
    names: Vec<String>,
    days: u32,
    expired: bool,
) -> anyhow::Result<CertificateParams> {
    let mut p = CertificateParams::new(names).context("certificate names")?;
    p.distinguished_name.push(DnType::CommonName, cn);
    p.key_usages = vec![
        KeyUsagePurpose::DigitalSignature,
        KeyUsagePurpose::KeyEncipherment,
    ];
    p.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    if expired {
        p.not_before = rcgen::date_time_ymd(2020, 1, 1);
        p.not_after = rcgen::date_time_ymd(2021, 1, 1);
    } else {
        set_validity(&mut p, days)?;
    }
    Ok(p)
}

/// Valid from the start of today (UTC) for `days`.
fn set_validity(p: &mut CertificateParams, days: u32) -> anyhow::Result<()> {
    let ymd = |d: jiff::civil::Date| {
        rcgen::date_time_ymd(i32::from(d.year()), d.month() as u8, d.day() as u8)
    };
    let today = jiff::tz::TimeZone::UTC
        .to_datetime(jiff::Timestamp::now())
        .date();
    let until = today
        .checked_add(jiff::Span::new().days(i64::from(days)))
        .context("--days past the calendar")?;
    p.not_before = ymd(today);
    p.not_after = ymd(until);
    Ok(())
}

/// `certs`.
pub fn run(args: &CertsArgs) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let ca_key = KeyPair::generate().context("CA key")?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).context("CA")?;
    ca.distinguished_name
        .push(DnType::CommonName, &args.ca_name);
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    set_validity(&mut ca, args.days)?;
    let ca_cert = ca.self_signed(&ca_key).context("signing the CA")?;
    write(&args.out, "ca.pem", &ca_cert.pem())?;
    write(&args.out, "ca.key", &ca_key.serialize_pem())?;
    let issuer = Issuer::new(ca, ca_key);
    let mut names = vec!["localhost".to_string(), "127.0.0.1".to_string()];
    names.extend(args.router_name.iter().cloned());
    let issue = |cn: &str, names: Vec<String>, expired: bool| -> anyhow::Result<()> {
        let key = KeyPair::generate().context("key")?;
        let cert = leaf(cn, names, args.days, expired)?
            .signed_by(&key, &issuer)
            .with_context(|| format!("signing {cn}"))?;
        let stem = if expired {
            format!("{cn}.expired")
        } else {
            cn.to_string()
        };
        write(&args.out, &format!("{stem}.pem"), &cert.pem())?;
        write(&args.out, &format!("{stem}.key"), &key.serialize_pem())?;
        Ok(())
    };
    issue("router", names, false)?;
    for d in &args.device {
        issue(d, vec![d.clone()], false)?;
    }
    for d in &args.expired {
        issue(d, vec![d.clone()], true)?;
    }
    println!(
        "wrote {}: ca.pem, router.pem and {} device certificate(s) ({} expired)",
        args.out.display(),
        args.device.len() + args.expired.len(),
        args.expired.len()
    );
    Ok(())
}
