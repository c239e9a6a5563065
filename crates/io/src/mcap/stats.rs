//! What reading an MCAP file reports besides its scans: the counts of what was read and
//! skipped, the topics asked for and not found, and the error that stops it (a truncated
//! file, bad magic, a record longer than the file).

use super::State;
use crate::Error;
use std::collections::{BTreeMap, BTreeSet};

/// Counts kept while reading.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct McapReadStats {
    /// Messages seen on any topic.
    pub messages_total: u64,
    /// Messages on the selected topics.
    pub messages_selected: u64,
    /// Scans yielded.
    pub scans: u64,
    /// Selected messages that could not be decoded (each yielded as an error).
    pub messages_skipped: u64,
    /// Chunks skipped for a bad CRC, length or compression.
    pub chunks_skipped: u64,
    /// Selected messages lost in skipped chunks (from the chunks' message indexes).
    pub messages_in_skipped_chunks: u64,
    /// Reading stopped early at a file-level error (truncation, bad magic, bad length).
    pub stopped_early: bool,
    /// Topics seen with their schema names.
    pub topics: BTreeMap<String, String>,
}

impl State {
    /// Queues the end-of-file errors: no PointCloud2 topic, or topics asked for that
    /// the file does not hold (each listing the topics it does).
    pub(super) fn finish_errors(&mut self) {
        let listing = || {
            let t: Vec<String> = self
                .stats
                .topics
                .iter()
                .map(|(t, s)| format!("{t} ({s})"))
                .collect();
            if t.is_empty() {
                "none".to_string()
            } else {
                t.join(", ")
            }
        };
        let mut errors = Vec::new();
        if self.opts.topics.is_empty() {
            if !self
                .stats
                .topics
                .values()
                .any(|s| s.ends_with("PointCloud2"))
            {
                errors.push(self.err(format!("no PointCloud2 topic; topics: {}", listing())));
            }
        } else {
            let seen: BTreeSet<&String> = self.stats.topics.keys().collect();
            for t in &self.opts.topics {
                if !seen.contains(t) {
                    errors.push(self.err(format!(
                        "topic `{t}` not in the file; topics: {}",
                        listing()
                    )));
                }
            }
        }
        errors.reverse();
        self.tail_errors = errors;
    }

    /// Ends reading on a file-level error, naming where it stopped.
    pub(super) fn fatal(&mut self, e: mcap::McapError) -> Error {
        self.done = true;
        self.chunk = None;
        self.stats.stopped_early = true;
        let cause = match e {
            mcap::McapError::UnexpectedEof => "file is truncated (it ends inside a record)".into(),
            mcap::McapError::BadMagic => {
                "not an MCAP file, or its end is damaged (bad magic)".into()
            }
            mcap::McapError::RecordTooLarge { opcode, len } => {
                format!(
                    "record (opcode {opcode:#04x}) announces {len} bytes, more than the file holds"
                )
            }
            other => other.to_string(),
        };
        let after = match &self.last_selected {
            Some((topic, i)) => format!("after topic {topic}, message {i}"),
            None => "before any selected message".to_string(),
        };
        self.err(format!(
            "{cause}, {after} ({} messages read in all)",
            self.stats.messages_total
        ))
    }
}
