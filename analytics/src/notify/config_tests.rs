//! `[notify]` parses strictly, states its defaults in deploy/analytics.toml, and names what is wrong.

use super::config::{NotifyConfig, SmtpSecurity};
use super::NotifyError;

const FULL: &str = r#"
on_complete = true
suppression_window_s = 3600.0
max_attempts = 3
[smtp]
host = "smtp.example.com"
security = "tls"
username = "twin"
password_env = "SITETWIN_TEST_SMTP_PASSWORD"
from = "Site Twin <twin@example.com>"
to = ["pm@example.com", "Lead <lead@example.com>"]
[[webhooks]]
name = "site-office"
url = "https://hooks.example.com/sitetwin"
secret = "whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw"
[[webhooks]]
name = "sms"
url = "http://127.0.0.1:8080/sms"
secret_env = "SITETWIN_TEST_SMS_SECRET"
"#;

fn parse(text: &str) -> Result<NotifyConfig, toml::de::Error> {
    toml::from_str(text)
}

fn key_of(e: NotifyError) -> String {
    match e {
        NotifyError::Config { key, .. } => key,
        other => format!("not a config error: {other}"),
    }
}

fn invalid_key(text: &str) -> Result<String, Box<dyn std::error::Error>> {
    match parse(text)?.validate() {
        Ok(()) => Err(format!("accepted:\n{text}").into()),
        Err(e) => Ok(key_of(e)),
    }
}

#[test]
fn the_deploy_example_states_the_defaults_and_no_file_means_them(
) -> Result<(), Box<dyn std::error::Error>> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/analytics.toml");
    let deployed: crate::AnalyticsConfig = toml::from_str(&std::fs::read_to_string(path)?)?;
    assert_eq!(deployed.notify, NotifyConfig::default());
    assert_eq!(parse("")?, NotifyConfig::default());
    NotifyConfig::default().validate()?;
    Ok(())
}

#[test]
fn a_full_config_parses_and_validates() -> Result<(), Box<dyn std::error::Error>> {
    let config = parse(FULL)?;
    config.validate()?;
    let smtp = config.smtp.as_ref().ok_or("no smtp")?;
    assert_eq!(
        (smtp.security, smtp.port_or_default()),
        (SmtpSecurity::Tls, 465)
    );
    assert_eq!(config.webhooks.len(), 2);
    assert_eq!(config.backoff_max_s, 60.0);
    assert!(
        !format!("{config:?}").contains("MfKQ9r8G"),
        "Debug shows a secret"
    );
    Ok(())
}

#[test]
fn the_smtp_port_defaults_by_security() -> Result<(), Box<dyn std::error::Error>> {
    for (security, port) in [("starttls", 587), ("tls", 465), ("plain", 25)] {
        let text = format!(
            "[smtp]\nhost = \"h\"\nsecurity = \"{security}\"\nfrom = \"a@b.c\"\nto = [\"d@e.f\"]\n"
        );
        let smtp = parse(&text)?.smtp.ok_or("no smtp")?;
        assert_eq!(smtp.port_or_default(), port);
    }
    let smtp =
        parse("[smtp]\nhost = \"h\"\nport = 2525\nfrom = \"a@b.c\"\nto = [\"d@e.f\"]\n")?.smtp;
    assert_eq!(
        smtp.map(|s| (s.security, s.port_or_default())),
        Some((SmtpSecurity::Starttls, 2525))
    );
    Ok(())
}

#[test]
fn bad_addresses_urls_secrets_and_numbers_name_their_key() -> Result<(), Box<dyn std::error::Error>>
{
    let smtp =
        |from: &str, to: &str| format!("[smtp]\nhost = \"h\"\nfrom = \"{from}\"\nto = [{to}]\n");
    assert_eq!(
        invalid_key(&smtp("not an address", "\"d@e.f\""))?,
        "smtp.from"
    );
    assert_eq!(
        invalid_key(&smtp("a@b.c", "\"d@e.f\", \"@nobody\""))?,
        "smtp.to[1]"
    );
    assert_eq!(invalid_key(&smtp("a@b.c", ""))?, "smtp.to");
    let user = "[smtp]\nhost = \"h\"\nusername = \"u\"\nfrom = \"a@b.c\"\nto = [\"d@e.f\"]\n";
    assert_eq!(invalid_key(user)?, "smtp.username");
    let hook = |url: &str, secret: &str| {
        format!("[[webhooks]]\nname = \"w\"\nurl = \"{url}\"\nsecret = \"{secret}\"\n")
    };
    let good_secret = "whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw";
    assert_eq!(
        invalid_key(&hook("ftp://example.com/x", good_secret))?,
        "webhooks[0].url"
    );
    assert_eq!(
        invalid_key(&hook("not a url", good_secret))?,
        "webhooks[0].url"
    );
    assert_eq!(
        invalid_key(&hook("/relative", good_secret))?,
        "webhooks[0].url"
    );
    let bad = invalid_key(&hook(
        "https://example.com",
        "MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw",
    ))?;
    assert_eq!(bad, "webhooks[0].secret");
    assert_eq!(
        invalid_key(&hook("https://example.com", "whsec_%%%"))?,
        "webhooks[0].secret"
    );
    let twice = format!(
        "{}{}",
        hook("https://a.example", good_secret),
        hook("https://b.example", good_secret)
    );
    assert_eq!(invalid_key(&twice)?, "webhooks[1].name");
    assert_eq!(invalid_key("max_attempts = 0")?, "max_attempts");
    assert_eq!(invalid_key("timeout_s = 0.0")?, "timeout_s");
    assert_eq!(
        invalid_key("backoff_initial_s = 5.0\nbackoff_max_s = 1.0")?,
        "backoff_max_s"
    );
    assert_eq!(
        invalid_key("suppression_window_s = -1.0")?,
        "suppression_window_s"
    );
    Ok(())
}

#[test]
fn unknown_keys_and_securities_are_rejected() {
    assert!(parse("retries = 3").is_err());
    assert!(
        parse("[smtp]\nhost = \"h\"\nsecurity = \"ssl\"\nfrom = \"a@b.c\"\nto = []\n").is_err()
    );
    assert!(parse("[[webhooks]]\nname = \"w\"\nurl = \"https://x\"\ntoken = \"t\"\n").is_err());
}

#[test]
fn secrets_from_missing_environment_variables_are_errors_at_start(
) -> Result<(), Box<dyn std::error::Error>> {
    let config = parse(FULL)?;
    let smtp = config.smtp.as_ref().ok_or("no smtp")?;
    // Neither variable is set in the test environment.
    let key = smtp.password_value().map_err(key_of).err();
    assert_eq!(key.as_deref(), Some("smtp.password_env"));
    let key = config.webhooks[1].key(1).map_err(key_of).err();
    assert_eq!(key.as_deref(), Some("webhooks[1].secret_env"));
    assert!(config.webhooks[0].key(0).is_ok_and(|k| !k.is_empty()));
    Ok(())
}
