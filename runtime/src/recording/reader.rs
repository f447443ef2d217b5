//! Reading a recording back: messages, traces and metadata.

use std::collections::BTreeMap;
use std::path::Path;

use msgs::Msg;

use super::{DIGEST_SCHEMA, Digest, PROFILE, TRACE_SCHEMA, TraceEvent};

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Its key (the channel's topic).
    pub key: String,
    /// Its log time (its stamp), ns.
    pub log_time: u64,
    /// The message; for one recorded as its digest, a message of its type with its header and
    /// nothing else.
    pub msg: Msg,
    /// Set where the recording holds only the message's digest ([`super::digested`]).
    pub digest: Option<Digest>,
    /// Its place among all the file's messages and trace events (0, 1, …).
    pub index: usize,
}

impl Recorded {
    /// Whether `msg` is this recorded message: the same encoding, or the digest's.
    pub fn is(&self, msg: &Msg) -> bool {
        match &self.digest {
            Some(d) => d.matches(msg),
            None => msgs::codec::encode(&self.msg).ok() == msgs::codec::encode(msg).ok(),
        }
    }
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
    recording_from_bytes(&bytes, &path.display().to_string())
}

/// The records of an MCAP file, its chunks decompressed, none longer than `limit` bytes: what
/// `mcap::MessageStream` reads, but bounded (its chunk reader takes a record's length as written
/// and reserves that much: a damaged or crafted length would abort the process).
struct Records<'a> {
    buf: &'a [u8],
    reader: mcap::sans_io::LinearReader,
}

impl<'a> Records<'a> {
    fn new(buf: &'a [u8], limit: usize) -> Self {
        Self {
            buf,
            reader: mcap::sans_io::LinearReader::new_with_options(
                mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(limit),
            ),
        }
    }
}

impl Iterator for Records<'_> {
    type Item = Result<mcap::records::Record<'static>, String>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                    let len = need.min(self.buf.len());
                    self.reader.insert(len).copy_from_slice(&self.buf[..len]);
                    self.reader.notify_read(len);
                    self.buf = &self.buf[len..];
                }
                Ok(mcap::sans_io::LinearReadEvent::Record { data, opcode }) => {
                    // Only the records a recording is read from are parsed, and only once their
                    // lengths are seen to fit (the parser reserves a string's length as written).
                    if !READ.contains(&opcode) {
                        continue;
                    }
                    if !lengths_fit(opcode, data) {
                        return Some(Err(format!(
                            "a length inside a record (opcode {opcode:#04x}) runs past its end"
                        )));
                    }
                    return Some(
                        mcap::parse_record(opcode, data)
                            .map(|r| r.into_owned())
                            .map_err(|e| e.to_string()),
                    );
                }
                Err(e) => return Some(Err(e.to_string())),
            }
        }
        None
    }
}

/// The MCAP opcodes of the records a recording is read from: header, schema, channel, message,
/// metadata (the MCAP specification's numbering). Every other record is passed over unparsed.
const READ: [u8; 5] = [0x01, 0x03, 0x04, 0x05, 0x0C];

/// Whether every length inside a record's `body` fits in it, by the MCAP specification's layout
/// of the record (strings and byte arrays: a u32 length, then the bytes; a map: a u32 length in
/// bytes, then key/value strings): so parsing it allocates no more than the body's size.
fn lengths_fit(opcode: u8, body: &[u8]) -> bool {
    /// What follows at `at`: a u32 length and that many bytes; returns the offset after them.
    fn prefixed(body: &[u8], at: usize) -> Option<usize> {
        let len = u32::from_le_bytes(body.get(at..at + 4)?.try_into().ok()?) as usize;
        let end = (at + 4).checked_add(len)?;
        (end <= body.len()).then_some(end)
    }
    /// A map<string, string> at `at`: its byte length fits, and so does every string inside.
    fn map(body: &[u8], at: usize) -> Option<usize> {
        let end = prefixed(body, at)?;
        let inner = &body[at + 4..end];
        let mut k = 0;
        while k < inner.len() {
            k = prefixed(inner, k)?;
            k = prefixed(inner, k)?;
        }
        Some(end)
    }
    let fits = || -> Option<()> {
        match opcode {
            // Header: profile, library.
            0x01 => prefixed(body, prefixed(body, 0)?).map(drop),
            // Schema: id (u16), name, encoding, data.
            0x03 => prefixed(body, prefixed(body, prefixed(body, 2)?)?).map(drop),
            // Channel: id, schema id (u16 each), topic, message encoding, metadata.
            0x04 => map(body, prefixed(body, prefixed(body, 4)?)?).map(drop),
            // Message: channel id, sequence, log and publish times (22 bytes), then the data.
            0x05 => (body.len() >= 22).then_some(()),
            // Metadata: name, metadata.
            0x0C => map(body, prefixed(body, 0)?).map(drop),
            _ => None,
        }
    };
    fits().is_some()
}

/// The longest record a recording may hold, bytes: its file's size, or room for the largest
/// message as JSON (inside a compressed chunk a record may be longer than the file).
fn record_limit(file_len: usize) -> usize {
    file_len.max(4 * msgs::codec::MAX_MESSAGE_BYTES)
}

/// [`read_recording`] of a file's bytes, named `where_` in what it says.
pub fn recording_from_bytes(bytes: &[u8], where_: &str) -> Result<Recording, String> {
    use mcap::records::Record;
    let mut records = Records::new(bytes, record_limit(bytes.len()));
    match records.next() {
        Some(Ok(Record::Header(h))) if h.profile == PROFILE => {}
        Some(Ok(Record::Header(h))) => {
            return Err(format!(
                "{where_}: an MCAP file, but not a forkflow recording (profile `{}`, library `{}`)",
                h.profile, h.library
            ));
        }
        Some(Err(e)) => return Err(format!("{where_}: not an MCAP file ({e})")),
        _ => return Err(format!("{where_}: an MCAP file without a header")),
    }
    let mut out = Recording::default();
    // Schema id → name; channel id → (topic, schema name, message encoding).
    let mut schemas: std::collections::HashMap<u16, String> = Default::default();
    let mut channels: std::collections::HashMap<u16, (String, String, String)> = Default::default();
    let mut i = 0usize;
    for r in records {
        let damaged = |e: String| {
            format!("{where_}: cut short or damaged after {i} messages ({e}); nothing was replayed")
        };
        let (header, data) = match r.map_err(damaged)? {
            Record::Metadata(m) => {
                out.metadata.insert(m.name, m.metadata);
                continue;
            }
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
                continue;
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channels.insert(c.id, (c.topic, schema, c.message_encoding));
                continue;
            }
            Record::Message { header, data } => (header, data),
            _ => continue,
        };
        let Some((topic, schema, encoding)) = channels.get(&header.channel_id) else {
            return Err(damaged(format!(
                "a message on channel {}, which the file never declares",
                header.channel_id
            )));
        };
        let schema = schema.as_str();
        // The 3D panel's channels (Foxglove's schemas) are for viewers only.
        if schema.starts_with("foxglove.") && encoding == "protobuf" {
            continue;
        }
        if !schema.starts_with("forkflow.") || encoding != "json" {
            return Err(format!(
                "{where_}: channel `{topic}` (schema `{schema}`, encoding `{encoding}`) is not a forkflow channel"
            ));
        }
        let undecodable = |e: serde_json::Error| {
            format!(
                "{where_}: message {} on `{topic}` does not decode as `{schema}`: {e}",
                header.sequence
            )
        };
        let index = i;
        i += 1;
        if schema == TRACE_SCHEMA {
            let event: TraceEvent = serde_json::from_slice(&data).map_err(undecodable)?;
            out.traces.push(TraceEntry {
                index,
                key: topic.clone(),
                event,
            });
            continue;
        }
        if schema == DIGEST_SCHEMA {
            let d: Digest = serde_json::from_slice(&data).map_err(undecodable)?;
            let msg = match msgs::MsgKind::from_name(&d.kind) {
                Some(msgs::MsgKind::Points) => {
                    let mut p = msgs::zeroed_box::<msgs::ObstaclePoints>();
                    p.header = d.header;
                    Msg::from(p)
                }
                _ => {
                    return Err(format!(
                        "{where_}: message {} on `{topic}` is a digest of a `{}`, which this version never records so",
                        header.sequence, d.kind
                    ));
                }
            };
            out.messages.push(Recorded {
                key: topic.clone(),
                log_time: header.log_time,
                msg,
                digest: Some(d),
                index,
            });
            continue;
        }
        let msg: Msg = serde_json::from_slice(&data).map_err(undecodable)?;
        out.messages.push(Recorded {
            key: topic.clone(),
            log_time: header.log_time,
            msg,
            digest: None,
            index,
        });
    }
    Ok(out)
}
