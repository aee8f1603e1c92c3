//! `[notify]`: which status changes are sent, how deliveries are retried, and where they go.

use super::NotifyError;

/// How notifications are sent. No `smtp` and no `webhooks`: every notice is only logged.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NotifyConfig {
    /// Also notify when a column becomes `complete` (`ahead` and `behind` always are).
    pub on_complete: bool,
    /// The same column and status is not notified again within this much scan time, s.
    pub suppression_window_s: f64,
    /// Tries per delivery, the first included (≥ 1).
    pub max_attempts: u32,
    /// Wait after the first failed try, s; doubled after each further one…
    pub backoff_initial_s: f64,
    /// … up to this, s.
    pub backoff_max_s: f64,
    /// Bound of one try (connect, send, answer), s.
    pub timeout_s: f64,
    /// E-mail (`[notify.smtp]`).
    pub smtp: Option<SmtpConfig>,
    /// HTTP webhooks (`[[notify.webhooks]]`).
    pub webhooks: Vec<WebhookConfig>,
}

impl Default for NotifyConfig {
    fn default() -> Self {
        Self {
            on_complete: false,
            suppression_window_s: 21_600.0,
            max_attempts: 5,
            backoff_initial_s: 1.0,
            backoff_max_s: 60.0,
            timeout_s: 10.0,
            smtp: None,
            webhooks: Vec::new(),
        }
    }
}

/// A secret from the config file; `Debug` does not show it.
#[derive(Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct Secret(pub String);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(***)")
    }
}

/// Transport security of the SMTP connection.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SmtpSecurity {
    /// Plain connection upgraded with STARTTLS (required), port 587 by default.
    #[default]
    Starttls,
    /// Implicit TLS from the first byte (SMTPS), port 465 by default.
    Tls,
    /// No encryption, for a relay on the same host or network, port 25 by default.
    Plain,
}

/// `[notify.smtp]`: one message per notice to every `to` address.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmtpConfig {
    /// Server host name (checked against its TLS certificate).
    pub host: String,
    /// Server port; default by `security`: 587, 465 or 25.
    #[serde(default)]
    pub port: Option<u16>,
    /// `starttls` (default), `tls` or `plain`.
    #[serde(default)]
    pub security: SmtpSecurity,
    /// Login; none: no authentication.
    #[serde(default)]
    pub username: Option<String>,
    /// Password, in the file…
    #[serde(default)]
    pub password: Option<Secret>,
    /// … or the name of the environment variable holding it.
    #[serde(default)]
    pub password_env: Option<String>,
    /// Sender, `Site Twin <twin@example.com>` or a bare address.
    pub from: String,
    /// Recipients.
    pub to: Vec<String>,
}

impl SmtpConfig {
    /// The port to connect to: `port`, or the default of `security`.
    pub fn port_or_default(&self) -> u16 {
        self.port.unwrap_or(match self.security {
            SmtpSecurity::Starttls => 587,
            SmtpSecurity::Tls => 465,
            SmtpSecurity::Plain => 25,
        })
    }

    /// The password (`password`, or the variable `password_env` names); none without either.
    pub fn password_value(&self) -> Result<Option<String>, NotifyError> {
        match (&self.password, &self.password_env) {
            (Some(p), _) => Ok(Some(p.0.clone())),
            (None, Some(var)) => env_secret("smtp.password_env", var).map(Some),
            (None, None) => Ok(None),
        }
    }
}

/// `[[notify.webhooks]]`: a JSON POST per notice, signed per Standard Webhooks.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WebhookConfig {
    /// Name of the target: the `recipient` of its rows and logs (the URL may hold a token).
    pub name: String,
    /// `http://` or `https://` URL the payload is POSTed to.
    pub url: String,
    /// Signing secret, `whsec_<base64>`…
    #[serde(default)]
    pub secret: Option<Secret>,
    /// … or the name of the environment variable holding it.
    #[serde(default)]
    pub secret_env: Option<String>,
}

impl WebhookConfig {
    /// The HMAC key: the secret's base64 after `whsec_`, decoded.
    pub fn key(&self, index: usize) -> Result<Vec<u8>, NotifyError> {
        let key = format!("webhooks[{index}].secret");
        let text = match (&self.secret, &self.secret_env) {
            (Some(s), None) => s.0.clone(),
            (None, Some(var)) => env_secret(&format!("webhooks[{index}].secret_env"), var)?,
            _ => return Err(NotifyError::config(key, "give one of secret or secret_env")),
        };
        super::sign::decode_secret(&text).map_err(|reason| NotifyError::config(key, reason))
    }
}

fn env_secret(key: &str, var: &str) -> Result<String, NotifyError> {
    std::env::var(var)
        .map_err(|e| NotifyError::config(key, format!("environment variable {var}: {e}")))
}

impl NotifyConfig {
    /// Checks the numbers, addresses, URLs and secrets (environment variables are read at start).
    pub fn validate(&self) -> Result<(), NotifyError> {
        self.validate_timing()?;
        if let Some(smtp) = &self.smtp {
            validate_smtp(smtp)?;
        }
        for (i, hook) in self.webhooks.iter().enumerate() {
            validate_webhook(i, hook)?;
            if self.webhooks[..i].iter().any(|h| h.name == hook.name) {
                let reason = format!("{:?} is used twice", hook.name);
                return Err(NotifyError::config(format!("webhooks[{i}].name"), reason));
            }
        }
        Ok(())
    }

    fn validate_timing(&self) -> Result<(), NotifyError> {
        for (key, v, min) in [
            ("suppression_window_s", self.suppression_window_s, 0.0),
            ("backoff_initial_s", self.backoff_initial_s, 0.0),
            ("backoff_max_s", self.backoff_max_s, self.backoff_initial_s),
        ] {
            if !(v.is_finite() && v >= min) {
                return Err(NotifyError::config(
                    key,
                    format!("must be ≥ {min}, got {v}"),
                ));
            }
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            let reason = format!("must be positive, got {}", self.timeout_s);
            return Err(NotifyError::config("timeout_s", reason));
        }
        if self.max_attempts == 0 {
            return Err(NotifyError::config("max_attempts", "must be ≥ 1, got 0"));
        }
        Ok(())
    }
}

fn validate_smtp(smtp: &SmtpConfig) -> Result<(), NotifyError> {
    if smtp.host.trim().is_empty() {
        return Err(NotifyError::config("smtp.host", "is empty"));
    }
    parse_mailbox("smtp.from", &smtp.from)?;
    if smtp.to.is_empty() {
        return Err(NotifyError::config("smtp.to", "names no recipient"));
    }
    for (i, to) in smtp.to.iter().enumerate() {
        parse_mailbox(&format!("smtp.to[{i}]"), to)?;
    }
    if smtp.password.is_some() && smtp.password_env.is_some() {
        let reason = "give one of password or password_env";
        return Err(NotifyError::config("smtp.password", reason));
    }
    let has_password = smtp.password.is_some() || smtp.password_env.is_some();
    if smtp.username.is_some() != has_password {
        let reason = "username and a password (or password_env) go together";
        return Err(NotifyError::config("smtp.username", reason));
    }
    Ok(())
}

/// An e-mail address (`Name <a@b>` or `a@b`) as lettre reads it.
pub(crate) fn parse_mailbox(
    key: &str,
    text: &str,
) -> Result<lettre::message::Mailbox, NotifyError> {
    text.parse()
        .map_err(|e| NotifyError::config(key, format!("{text:?} is not an e-mail address: {e}")))
}

fn validate_webhook(i: usize, hook: &WebhookConfig) -> Result<(), NotifyError> {
    if hook.name.trim().is_empty() {
        return Err(NotifyError::config(
            format!("webhooks[{i}].name"),
            "is empty",
        ));
    }
    let key = format!("webhooks[{i}].url");
    let uri: ureq::http::Uri = hook
        .url
        .parse()
        .map_err(|e| NotifyError::config(&key, format!("{:?} is not a URL: {e}", hook.url)))?;
    let scheme_ok = matches!(uri.scheme_str(), Some("http" | "https"));
    if !scheme_ok || uri.host().is_none() {
        let reason = format!(
            "{:?} is not an http:// or https:// URL with a host",
            hook.url
        );
        return Err(NotifyError::config(key, reason));
    }
    if hook.secret_env.is_none() {
        hook.key(i)?;
    } else if hook.secret.is_some() {
        let reason = "give one of secret or secret_env";
        return Err(NotifyError::config(format!("webhooks[{i}].secret"), reason));
    }
    Ok(())
}
