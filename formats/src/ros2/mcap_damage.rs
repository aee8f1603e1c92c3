//! What a pass over a bag read, and what it could not: [`BagRead`], one [`BagDamage`] per
//! damaged region.

use super::mcap_scan::ScanChannel;
use std::fmt;

/// What one pass over a bag read, and the damage it found.
#[derive(Debug, Clone, Default)]
pub struct BagRead {
    /// Messages read (every topic, whether handed on or not).
    pub messages: u64,
    /// Log time of the first and the last message read, ns since the epoch.
    pub span_ns: Option<(u64, u64)>,
    /// Chunks read whole.
    pub chunks: u64,
    /// The file ends as MCAP files end (data end, summary, footer).
    pub complete: bool,
    /// Messages the summary's statistics count, when the summary was read.
    pub summary_messages: Option<u64>,
    /// Messages on a channel whose record was lost with a damaged chunk (skipped).
    pub unknown_channel: u64,
    /// Damaged regions, in file order.
    pub damage: Vec<BagDamage>,
    pub(crate) channels: Vec<ScanChannel>,
}

/// One damaged region of a bag and what was lost with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagDamage {
    /// Byte offset of the region in the file.
    pub offset: u64,
    /// Bytes in the region (all of them skipped).
    pub bytes: u64,
    /// What was wrong.
    pub kind: DamageKind,
    /// Messages lost with it, where the file says (a dropped chunk's message indexes).
    pub messages: Option<u64>,
    /// Log-time span of the damaged chunk, ns since the epoch, where its header gives it (what
    /// was lost lies in it; salvaged messages too).
    pub span_ns: Option<(u64, u64)>,
    /// Messages used from it all the same: the complete records before the cut in a torn
    /// uncompressed chunk.
    pub salvaged: u64,
}

/// What was wrong with a damaged region.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DamageKind {
    /// The file ends inside this record: it was cut short (a power loss, a full disk).
    Truncated,
    /// A chunk whose CRC or compression does not check: dropped whole.
    BadChunk {
        /// What the check found.
        reason: String,
    },
    /// A record outside chunks that does not parse.
    BadRecord {
        /// Its opcode.
        opcode: u8,
        /// What the parser found.
        reason: String,
    },
    /// A record whose length runs past the end of the file while more chunks follow: its length
    /// field is damaged; reading resumed at the next consistent chunk.
    BadLength {
        /// The opcode read.
        opcode: u8,
        /// The length read.
        len: u64,
    },
}

impl fmt::Display for DamageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DamageKind::Truncated => write!(f, "the file ends inside this record (cut short)"),
            DamageKind::BadChunk { reason } => write!(f, "chunk dropped: {reason}"),
            DamageKind::BadRecord { opcode, reason } => {
                write!(f, "record (opcode {opcode:#04x}) does not parse: {reason}")
            }
            DamageKind::BadLength { opcode, len } => write!(
                f,
                "record (opcode {opcode:#04x}) claims {len} bytes, past the end of the file"
            ),
        }
    }
}

impl fmt::Display for BagDamage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} bytes at offset {}: {}",
            self.bytes, self.offset, self.kind
        )?;
        if let Some(n) = self.messages {
            write!(f, "; {n} messages")?;
        }
        if self.salvaged > 0 {
            write!(f, "; {} messages before the cut used", self.salvaged)?;
        }
        if let Some((a, b)) = self.span_ns {
            write!(
                f,
                "; log time {:.3}–{:.3} s",
                a as f64 * 1e-9,
                b as f64 * 1e-9
            )?;
        }
        Ok(())
    }
}

impl BagRead {
    pub(crate) fn saw_message(&mut self, log_time: u64) {
        self.messages += 1;
        self.span_ns = Some(match self.span_ns {
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
            None => (log_time, log_time),
        });
    }

    /// Whether anything was lost.
    pub fn is_damaged(&self) -> bool {
        !self.damage.is_empty() || self.unknown_channel > 0
    }

    /// Bytes skipped in damaged regions.
    pub fn bytes_lost(&self) -> u64 {
        self.damage.iter().map(|d| d.bytes).sum()
    }

    /// Messages known lost: the summary's count less those read where the summary survived,
    /// else what the dropped chunks' indexes list. A cut-off tail's messages are not counted
    /// (nothing in the file says how many there were): see [`BagRead::loss_is_counted`].
    pub fn messages_lost(&self) -> u64 {
        if let Some(total) = self.summary_messages {
            return total.saturating_sub(self.messages);
        }
        self.damage.iter().filter_map(|d| d.messages).sum::<u64>() + self.unknown_channel
    }

    /// Whether [`BagRead::messages_lost`] counts every lost message.
    pub fn loss_is_counted(&self) -> bool {
        self.summary_messages.is_some() || self.damage.iter().all(|d| d.messages.is_some())
    }

    /// Seconds of log time the damaged regions span, where their chunk headers tell.
    pub fn span_lost_s(&self) -> f64 {
        self.damage
            .iter()
            .filter_map(|d| d.span_ns)
            .map(|(a, b)| b.saturating_sub(a) as f64 * 1e-9)
            .sum()
    }

    /// One line for a log or a report: what was read and what was lost.
    pub fn describe(&self) -> String {
        let span = self.span_ns.map_or(String::from("no messages"), |(a, b)| {
            format!("log time {:.3}–{:.3} s", a as f64 * 1e-9, b as f64 * 1e-9)
        });
        let mut line = format!(
            "read {} messages in {} whole chunks ({span})",
            self.messages, self.chunks
        );
        if !self.is_damaged() {
            line.push_str("; no damage found");
            return line;
        }
        let messages = if self.loss_is_counted() {
            format!("{} messages", self.messages_lost())
        } else if self.messages_lost() > 0 {
            format!(
                "{} messages and those of a cut-off tail (not counted in the file)",
                self.messages_lost()
            )
        } else {
            "the messages of a cut-off tail (not counted in the file)".into()
        };
        line.push_str(&format!(
            "; lost {messages}, {} bytes in {} damaged regions",
            self.bytes_lost(),
            self.damage.len(),
        ));
        for d in &self.damage {
            line.push_str(&format!("; {d}"));
        }
        line
    }
}
