//! The demo's mail server: a minimal SMTP receiver (RFC 5321's commands a client needs: EHLO/HELO, MAIL,
//! RCPT, DATA, RSET, NOOP, QUIT) on loopback, so `demo --scenario columns` sends its notifications by
//! real SMTP and reports what arrived.

use std::sync::{Arc, Mutex, PoisonError};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpListener;

/// One message received.
#[derive(Debug, Clone, PartialEq)]
pub struct Mail {
    /// Envelope recipients.
    pub to: Vec<String>,
    /// The `Subject:` header (as sent, possibly RFC 2047-encoded).
    pub subject: String,
}

/// A running receiver.
pub struct SmtpSink {
    /// The port it listens on (127.0.0.1).
    pub port: u16,
    mails: Arc<Mutex<Vec<Mail>>>,
}

impl SmtpSink {
    /// Listens on an ephemeral loopback port and serves connections until the process ends.
    pub async fn start() -> std::io::Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0").await?;
        let port = listener.local_addr()?.port();
        let mails = Arc::new(Mutex::new(Vec::new()));
        let store = Arc::clone(&mails);
        tokio::spawn(async move {
            while let Ok((stream, _)) = listener.accept().await {
                let store = Arc::clone(&store);
                tokio::spawn(async move {
                    if let Err(e) = serve(stream, store).await {
                        tracing::debug!("demo smtp session ended: {e}");
                    }
                });
            }
        });
        Ok(Self { port, mails })
    }

    /// Every message received so far.
    pub fn mails(&self) -> Vec<Mail> {
        self.mails
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

async fn serve(stream: tokio::net::TcpStream, store: Arc<Mutex<Vec<Mail>>>) -> std::io::Result<()> {
    let (read, mut write) = stream.into_split();
    let mut lines = BufReader::new(read).lines();
    write.write_all(b"220 sitetwin-demo ESMTP\r\n").await?;
    let mut to = Vec::new();
    while let Some(line) = lines.next_line().await? {
        let verb = line.get(..4).unwrap_or("").to_ascii_uppercase();
        let reply: &[u8] = match verb.as_str() {
            "EHLO" => b"250-sitetwin-demo\r\n250 8BITMIME\r\n",
            "HELO" | "MAIL" | "RSET" | "NOOP" => {
                if verb == "RSET" {
                    to.clear();
                }
                b"250 OK\r\n"
            }
            "RCPT" => {
                let addr = line.split(':').nth(1).unwrap_or("").trim();
                to.push(addr.trim_matches(|c| c == '<' || c == '>').to_string());
                b"250 OK\r\n"
            }
            "DATA" => {
                write.write_all(b"354 end with .\r\n").await?;
                let mut subject = String::new();
                while let Some(l) = lines.next_line().await? {
                    if l == "." {
                        break;
                    }
                    if subject.is_empty() {
                        if let Some(s) = l.strip_prefix("Subject:") {
                            subject = s.trim().to_string();
                        }
                    }
                }
                store
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .push(Mail {
                        to: std::mem::take(&mut to),
                        subject,
                    });
                b"250 queued\r\n"
            }
            "QUIT" => {
                write.write_all(b"221 bye\r\n").await?;
                return Ok(());
            }
            _ => b"502 not implemented\r\n",
        };
        write.write_all(reply).await?;
    }
    Ok(())
}
