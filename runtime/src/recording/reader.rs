//! Reading a recording back: messages, traces and metadata.

use std::collections::BTreeMap;
use std::path::Path;

use msgs::Msg;

use super::{PROFILE, TRACE_SCHEMA, TraceEvent};

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Its key (the channel's topic).
    pub key: String,
    /// Its log time (its stamp), ns.
    pub log_time: u64,
    /// The message.
    pub msg: Msg,
    /// Its place among all the file's messages and trace events (0, 1, …).
    pub index: usize,
}

/// One event of a node's trace in a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceEntry {
    /// Its place among all the file's messages and trace events (0, 1, …).
    pub index: usize,
    /// Its key ([`trace_key`]).
    pub key: String,
    /// The event.
    pub event: TraceEvent,
}

/// A whole recording.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The messages, in file order.
    pub messages: Vec<Recorded>,
    /// The trace events, in file order.
    pub traces: Vec<TraceEntry>,
    /// The metadata records: name → pairs.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
}

/// Reads a whole recording's messages, in file order (see [`read_recording`]).
pub fn read(path: &Path) -> Result<Vec<Recorded>, String> {
    read_recording(path).map(|r| r.messages)
}

/// Reads a whole recording. A file that is not MCAP, is cut short, or is MCAP but not a
/// forkflow recording is refused with a message that says which.
pub fn read_recording(path: &Path) -> Result<Recording, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let where_ = path.display();
    let mut records = mcap::read::LinearReader::new(&bytes)
        .map_err(|e| format!("{where_}: not an MCAP file ({e})"))?;
    match records.next() {
        Some(Ok(mcap::records::Record::Header(h))) if h.profile == PROFILE => {}
        Some(Ok(mcap::records::Record::Header(h))) => {
            return Err(format!(
                "{where_}: an MCAP file, but not a forkflow recording (profile `{}`, library `{}`)",
                h.profile, h.library
            ));
        }
        Some(Err(e)) => return Err(format!("{where_}: not an MCAP file ({e})")),
        _ => return Err(format!("{where_}: an MCAP file without a header")),
    }
    let mut out = Recording::default();
    // Metadata records sit between the chunks; a damaged file is reported by the message
    // stream below, with how far it got.
    for r in records.by_ref() {
        match r {
            Ok(mcap::records::Record::Metadata(m)) => {
                out.metadata.insert(m.name, m.metadata);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| format!("{where_}: not an MCAP file ({e})"))?;
    for (i, m) in stream.enumerate() {
        let m = m.map_err(|e| {
            format!("{where_}: cut short or damaged after {i} messages ({e}); nothing was replayed")
        })?;
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.as_str())
            .unwrap_or("");
        if !schema.starts_with("forkflow.") || m.channel.message_encoding != "json" {
            return Err(format!(
                "{where_}: channel `{}` (schema `{schema}`, encoding `{}`) is not a forkflow channel",
                m.channel.topic, m.channel.message_encoding
            ));
        }
        let undecodable = |e: serde_json::Error| {
            format!(
                "{where_}: message {} on `{}` does not decode as `{schema}`: {e}",
                m.sequence, m.channel.topic
            )
        };
        if schema == TRACE_SCHEMA {
            let event: TraceEvent = serde_json::from_slice(&m.data).map_err(undecodable)?;
            out.traces.push(TraceEntry {
                index: i,
                key: m.channel.topic.clone(),
                event,
            });
            continue;
        }
        let msg: Msg = serde_json::from_slice(&m.data).map_err(undecodable)?;
        out.messages.push(Recorded {
            key: m.channel.topic.clone(),
            log_time: m.log_time,
            msg,
            index: i,
        });
    }
    Ok(out)
}
