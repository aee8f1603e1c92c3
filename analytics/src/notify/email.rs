//! E-mail over SMTP (lettre on tokio): one plain-text message per notice to every recipient.

use super::config::{parse_mailbox, SmtpConfig, SmtpSecurity};
use super::retry::AttemptError;
use super::{Notice, NotifyError};
use lettre::message::{header::ContentType, Mailbox};
use lettre::transport::smtp::authentication::Credentials;
use lettre::{AsyncSmtpTransport, AsyncTransport, Message, Tokio1Executor};

/// A connected-on-demand SMTP sender with its envelope.
pub(crate) struct Mailer {
    transport: AsyncSmtpTransport<Tokio1Executor>,
    from: Mailbox,
    to: Vec<Mailbox>,
    recipient: String,
}

impl Mailer {
    /// The transport for `config` (reads `password_env`); each command bounded by `timeout_s`.
    pub(crate) fn new(config: &SmtpConfig, timeout_s: f64) -> Result<Self, NotifyError> {
        let tls_error = |e: lettre::transport::smtp::Error| {
            NotifyError::config("smtp.host", format!("TLS for {:?}: {e}", config.host))
        };
        let builder = match config.security {
            SmtpSecurity::Starttls => {
                AsyncSmtpTransport::<Tokio1Executor>::starttls_relay(&config.host)
                    .map_err(tls_error)?
            }
            SmtpSecurity::Tls => {
                AsyncSmtpTransport::<Tokio1Executor>::relay(&config.host).map_err(tls_error)?
            }
            SmtpSecurity::Plain => {
                AsyncSmtpTransport::<Tokio1Executor>::builder_dangerous(&config.host)
            }
        };
        let mut builder = builder
            .port(config.port_or_default())
            .timeout(Some(super::retry::duration(timeout_s)));
        if let (Some(user), Some(password)) = (&config.username, config.password_value()?) {
            builder = builder.credentials(Credentials::new(user.clone(), password));
        }
        let to = config
            .to
            .iter()
            .enumerate()
            .map(|(i, t)| parse_mailbox(&format!("smtp.to[{i}]"), t))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            transport: builder.build(),
            from: parse_mailbox("smtp.from", &config.from)?,
            recipient: recipient_list(&to),
            to,
        })
    }

    /// Every recipient, as the rows and logs name them: `a@x, b@y`.
    pub(crate) fn recipient(&self) -> &str {
        &self.recipient
    }

    /// The message of `notice`: its subject, its body as plain text.
    pub(crate) fn message(&self, notice: &Notice) -> Result<Message, AttemptError> {
        let mut builder = Message::builder()
            .from(self.from.clone())
            .subject(notice.subject.clone())
            .header(ContentType::TEXT_PLAIN);
        for to in &self.to {
            builder = builder.to(to.clone());
        }
        builder
            .body(notice.body.clone())
            .map_err(|e| AttemptError::Permanent(format!("cannot build the message: {e}")))
    }

    /// One try at sending `message`.
    pub(crate) async fn send(&self, message: &Message) -> Result<(), AttemptError> {
        match self.transport.send(message.clone()).await {
            Ok(_) => Ok(()),
            Err(e) => Err(classify(&e)),
        }
    }
}

fn recipient_list(to: &[Mailbox]) -> String {
    let addresses: Vec<String> = to.iter().map(|m| m.email.to_string()).collect();
    addresses.join(", ")
}

/// An SMTP 5xx reply is permanent (the server refuses the message or a recipient); the rest (4xx,
/// connection, TLS, timeout) may pass on another try.
fn classify(e: &lettre::transport::smtp::Error) -> AttemptError {
    let text = error_chain(e);
    if e.is_permanent() {
        AttemptError::Permanent(text)
    } else {
        AttemptError::Retry(text)
    }
}

/// The error and its sources, `: `-joined (lettre's top-level text alone often says only "Connection
/// error").
pub(crate) fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn smtp() -> SmtpConfig {
        SmtpConfig {
            host: "127.0.0.1".into(),
            port: Some(2525),
            security: SmtpSecurity::Plain,
            username: None,
            password: None,
            password_env: None,
            from: "Site Twin <twin@example.com>".into(),
            to: vec![
                "pm@example.com".into(),
                "Site Lead <lead@example.com>".into(),
            ],
        }
    }

    #[test]
    fn the_recipient_lists_every_address_and_the_message_has_the_notice_text(
    ) -> Result<(), Box<dyn std::error::Error>> {
        let mailer = Mailer::new(&smtp(), 5.0)?;
        assert_eq!(mailer.recipient(), "pm@example.com, lead@example.com");
        let notice = crate::notify::notifier::tests::notice("C-7", "behind", 0);
        let message = mailer.message(&notice).map_err(|e| format!("{e:?}"))?;
        let text = String::from_utf8_lossy(&message.formatted()).to_string();
        assert!(text.contains("Subject: C-7 is behind"), "{text}");
        assert!(
            text.contains("To: pm@example.com, \"Site Lead\" <lead@example.com>"),
            "{text}"
        );
        assert_eq!(message.envelope().to().len(), 2);
        Ok(())
    }
}
