//! Recordings of a graph's outputs as MCAP files (the log format Foxglove and most robotics tools
//! open): `forkflow record`, `forkflow sim --record`, `forkflow replay`.
//!
//! Layout: the header's profile is `forkflow`; one channel per key
//! (`forkflow/<robot>/<node>/<output>`), with the schema `forkflow.<type>` (JSON Schema); each
//! message is the JSON of [`msgs::Msg`] (`{"Odometry": {…}}`: the type's name, then its fields),
//! which a viewer decodes and plots as is and which reads back into the same message bit for bit
//! (floating-point numbers are written in their shortest round-tripping form). Log and publish
//! times are the messages' own stamps (graph time, ns), so a recording is on the graph's clock.
//! Chunks are LZ4-compressed (JSON of grids and scans shrinks several times). The file is written
//! beside its final name and renamed when complete: an interrupted recording never leaves a
//! truncated file under the name asked for. A scan's beams without a return (`inf`) are `null` in
//! JSON and read back as `inf`.
//!
//! A recording made by `forkflow run --record` also holds each node's *trace*: on the channel
//! `forkflow/<robot>/@trace/<node>` (schema `forkflow.Trace`), every call the node's operator got,
//! in the order it got them — each input message whole, each tick, the stop — as
//! [`TraceEvent`]s; and a `forkflow.run` metadata record with the dataflow file's text, the
//! command line's overrides, the machine, the speed and the tick. The operators are deterministic
//! functions of that sequence (no clock, no randomness), so `forkflow replay` rebuilds each
//! operator and drives it with its trace: its outputs must be the recorded ones, bit for bit.
//! While such a run goes, each node appends its calls and its outputs to a file of its own
//! ([`Tracer`]: a copy in the loop, the encoding and writing on a low-priority thread, nothing on
//! the network, nothing dropped); the supervisor merges the files into the recording at the end
//! ([`write_run_recording`]).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use msgs::{Msg, MsgKind};
use serde::{Deserialize, Serialize};

/// The MCAP profile of a forkflow recording.
pub const PROFILE: &str = "forkflow";

/// The schema name of a trace channel.
pub const TRACE_SCHEMA: &str = "forkflow.Trace";

/// The name of the metadata record of a `forkflow run --record` recording.
pub const RUN_METADATA: &str = "forkflow.run";

/// One call a node's operator got (`forkflow run --record`): what a replay does again, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TraceEvent {
    /// The node's process built its operator (the first event, and again after a restart): a
    /// replay builds a fresh one.
    Start,
    /// `on_input(input, msg)`, with the message as the operator read it.
    Input {
        /// The input's name.
        input: String,
        /// The message.
        msg: Msg,
    },
    /// `on_tick`.
    Tick,
    /// `on_stop` (the process is ending).
    Stop,
    /// (In a recording only.) `on_input(input, msg)` where `msg` is the `index`-th message
    /// (from 0) recorded on `key`, the output that sent it: the recording holds it once.
    InputFrom {
        /// The input's name.
        input: String,
        /// The output's key (`forkflow/<robot>/<node>/<output>`).
        key: String,
        /// Its place among the messages recorded on `key`.
        index: u64,
    },
}

/// The key a node puts its trace on while it is recorded.
pub fn trace_key(robot: &str, node: &str) -> String {
    format!("forkflow/{robot}/@trace/{node}")
}

/// Writes a recording.
pub struct RecordingWriter {
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, (u16, u32)>,
    part: PathBuf,
    path: PathBuf,
    messages: u64,
    traced: u64,
}

/// The JSON Schema of a trace channel.
fn trace_schema() -> String {
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "forkflow trace event",
        "description": "One call a node's operator got: \"Start\", \"Tick\", \"Stop\", or {\"Input\": {\"input\": name, \"msg\": message}}.",
    })
    .to_string()
}

/// The JSON Schema of a message type's channel (recordings and the Foxglove bridge).
pub fn schema_of(kind: MsgKind) -> String {
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": format!("forkflow {kind}"),
        "description": format!(
            "A forkflow `{kind}` message: an object with one key, the message's type, holding its fields (header: stamp_ns, seq, frame)."
        ),
        "type": "object",
    })
    .to_string()
}

impl RecordingWriter {
    /// Starts a recording that will be at `path` once [`finish`](Self::finish)ed.
    pub fn create(path: &Path) -> Result<RecordingWriter, String> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        let file = File::create(&part).map_err(|e| format!("{}: {e}", part.display()))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile(PROFILE)
            .library(concat!("forkflow ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| format!("{}: {e}", part.display()))?;
        Ok(RecordingWriter {
            writer,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            part,
            path: path.to_path_buf(),
            messages: 0,
            traced: 0,
        })
    }

    /// Adds one message seen on `key`.
    pub fn write(&mut self, key: &str, msg: &Msg) -> Result<(), String> {
        let kind = msg.kind();
        let data = serde_json::to_vec(msg).map_err(|e| format!("{key}: {e}"))?;
        self.write_json(
            key,
            &format!("forkflow.{kind}"),
            || schema_of(kind),
            msg.header().stamp_ns,
            &data,
        )
    }

    /// Adds one event of a node's trace, put on `key` ([`trace_key`]), logged at `stamp_ns`.
    pub fn write_trace(
        &mut self,
        key: &str,
        event: &TraceEvent,
        stamp_ns: u64,
    ) -> Result<(), String> {
        let data = serde_json::to_vec(event).map_err(|e| format!("{key}: {e}"))?;
        self.write_json(key, TRACE_SCHEMA, trace_schema, stamp_ns, &data)?;
        self.traced += 1;
        Ok(())
    }

    /// Adds a metadata record (`name`, then string pairs).
    pub fn write_metadata(
        &mut self,
        name: &str,
        pairs: BTreeMap<String, String>,
    ) -> Result<(), String> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: pairs,
            })
            .map_err(|e| format!("{}: {e}", self.part.display()))
    }

    fn write_json(
        &mut self,
        key: &str,
        schema_name: &str,
        schema: impl FnOnce() -> String,
        stamp: u64,
        data: &[u8],
    ) -> Result<(), String> {
        let err = |e: mcap::McapError| format!("{}: {e}", self.part.display());
        let schema = match self.schemas.get(schema_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(schema_name, "jsonschema", schema().as_bytes())
                    .map_err(err)?;
                self.schemas.insert(schema_name.to_string(), id);
                id
            }
        };
        let (channel, seq) = match self.channels.get(key) {
            Some(&c) => c,
            None => {
                let id = self
                    .writer
                    .add_channel(schema, key, "json", &BTreeMap::new())
                    .map_err(|e| format!("{}: {e}", self.part.display()))?;
                (id, 0)
            }
        };
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: seq,
                    log_time: stamp,
                    publish_time: stamp,
                },
                data,
            )
            .map_err(|e| format!("{}: {e}", self.part.display()))?;
        self.channels
            .insert(key.to_string(), (channel, seq.wrapping_add(1)));
        self.messages += 1;
        Ok(())
    }

    /// Trace events written so far (counted in [`messages`](Self::messages) too).
    pub fn trace_events(&self) -> u64 {
        self.traced
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Channels (keys) so far.
    pub fn channels(&self) -> usize {
        self.channels.len()
    }

    /// Completes the file and gives it its name.
    pub fn finish(mut self) -> Result<PathBuf, String> {
        self.writer
            .finish()
            .map_err(|e| format!("{}: {e}", self.part.display()))?;
        drop(self.writer);
        std::fs::rename(&self.part, &self.path)
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        Ok(self.path)
    }
}

/// What a node recorded for replay appends to its trace file: a call its operator got, or a
/// message it sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Traced {
    /// A call.
    Event(TraceEvent),
    /// A message sent on `output`.
    Output {
        /// The output's name.
        output: String,
        /// The message.
        msg: Msg,
    },
}

/// A node's trace file while its run is recorded for replay (`forkflow run --record`): the
/// calls its operator gets and the messages it sends, in order, each as a length-prefixed
/// [`msgs::codec`] frame. The control loop only copies each message and hands it over; a
/// background thread of the node's own ([`crate::background_thread`]) encodes and writes. Nothing is dropped: when the thread is
/// 256 messages behind, the loop waits. A restarted node writes a file of its own
/// ([`life_file`]), which the recording takes after its predecessor's.
pub struct Tracer {
    tx: mpsc::SyncSender<Traced>,
    thread: std::thread::JoinHandle<Result<(), String>>,
}

/// The trace file of a node's life after `restarts` restarts: `path` for its first, then
/// `path.1`, `path.2`, … (a process killed mid-write leaves a frame cut short; its successor
/// starts a file of its own).
pub fn life_file(path: &Path, restarts: u32) -> PathBuf {
    if restarts == 0 {
        return path.to_path_buf();
    }
    let mut p = path.as_os_str().to_owned();
    p.push(format!(".{restarts}"));
    PathBuf::from(p)
}

/// Messages a tracer holds before the loop waits for its thread.
const TRACER_DEPTH: usize = 256;

impl Tracer {
    /// Creates the trace file at `path` ([`life_file`]).
    pub fn open(path: &Path) -> Result<Tracer, String> {
        let file =
            File::create(path).map_err(|e| format!("the trace file {}: {e}", path.display()))?;
        let (tx, rx) = mpsc::sync_channel::<Traced>(TRACER_DEPTH);
        let where_ = path.display().to_string();
        let thread = std::thread::Builder::new()
            .name("tracer".into())
            .spawn(move || {
                crate::background_thread();
                let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
                let mut flushed = Instant::now();
                let err = |e: std::io::Error| format!("the trace file {where_}: {e}");
                loop {
                    match rx.recv_timeout(Duration::from_millis(200)) {
                        Ok(t) => {
                            let bytes = msgs::codec::encode(&t).map_err(|e| e.to_string())?;
                            w.write_all(&(bytes.len() as u32).to_le_bytes())
                                .and_then(|()| w.write_all(&bytes))
                                .map_err(err)?;
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) => {}
                        Err(mpsc::RecvTimeoutError::Disconnected) => break,
                    }
                    // At most a second lost if the process is killed.
                    if flushed.elapsed() >= Duration::from_secs(1) {
                        w.flush().map_err(err)?;
                        flushed = Instant::now();
                    }
                }
                w.flush().map_err(err)
            })
            .map_err(|e| format!("the trace file {}: {e}", path.display()))?;
        Ok(Tracer { tx, thread })
    }

    /// A call of the operator (before it is made).
    pub fn event(&self, event: TraceEvent) {
        let _ = self.tx.send(Traced::Event(event));
    }

    /// A message the node sends on `output`.
    pub fn output(&self, output: &str, msg: Msg) {
        let _ = self.tx.send(Traced::Output {
            output: output.to_string(),
            msg,
        });
    }

    /// Writes what is still queued and closes the file.
    pub fn close(self) -> Result<(), String> {
        drop(self.tx);
        self.thread
            .join()
            .map_err(|_| "the tracer's thread panicked".to_string())?
    }
}

/// What [`write_run_recording`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecording {
    /// The file.
    pub path: PathBuf,
    /// Messages (outputs and trace events).
    pub messages: u64,
    /// Channels.
    pub channels: usize,
    /// Trace events.
    pub trace_events: u64,
    /// Nodes whose trace does not end with their stop (killed, or cut short): a replay of their
    /// last moments is incomplete. Empty normally.
    pub unfinished: Vec<String>,
    /// Nodes with a life before their last that ended without its stop (killed and restarted),
    /// and how many: what they sent after their last flush is not in the recording.
    pub cut: Vec<(String, usize)>,
    /// Inputs written as a reference to the output that sent them ([`TraceEvent::InputFrom`]).
    pub by_reference: u64,
}

/// One node's trace files (one per life), read frame by frame.
struct TraceReader {
    node: String,
    /// The files of its lives still to read.
    files: std::vec::IntoIter<PathBuf>,
    r: Option<std::io::BufReader<File>>,
    /// The stamp of the last message in it (what a tick or a stop is logged at).
    stamp: u64,
    /// Whether the last call read was a stop (`None`: no call read yet).
    stopped: Option<bool>,
    /// Lives that ended without their stop, before the last one.
    cut: usize,
}

impl TraceReader {
    /// The next frame, with the stamp to log it at; `None` at the end. A frame cut short ends
    /// its life's file.
    fn next(&mut self) -> Option<(u64, Traced)> {
        loop {
            let r = match &mut self.r {
                Some(r) => r,
                None => {
                    let f = File::open(self.files.next()?).ok()?;
                    if self.stopped == Some(false) {
                        self.cut += 1;
                    }
                    self.r.insert(std::io::BufReader::with_capacity(1 << 20, f))
                }
            };
            let Some(t) = read_frame(r) else {
                self.r = None;
                continue;
            };
            match &t {
                Traced::Output { msg, .. } | Traced::Event(TraceEvent::Input { msg, .. }) => {
                    self.stamp = msg.header().stamp_ns;
                }
                Traced::Event(_) => {}
            }
            if let Traced::Event(e) = &t {
                self.stopped = Some(matches!(e, TraceEvent::Stop));
            }
            return Some((self.stamp, t));
        }
    }
}

/// One length-prefixed frame; `None` at the end or for a frame cut short.
fn read_frame(r: &mut impl std::io::Read) -> Option<Traced> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len).ok()?;
    let mut buf = vec![0u8; u32::from_le_bytes(len) as usize];
    r.read_exact(&mut buf).ok()?;
    msgs::codec::decode(&buf).ok()
}

/// How many of an output's latest messages the recording remembers, to find an input's message
/// among them.
const REMEMBERED: usize = 256;

/// An output's latest messages: (index on its key, encoding).
type Latest = std::collections::VecDeque<(u64, Vec<u8>)>;

/// Makes the recording of a run recorded for replay, from its nodes' trace files
/// (`(node, file)`): every output on `forkflow/<robot>/<node>/<output>`, every call on
/// [`trace_key`], merged in stamp order (each node's own order kept), after a `forkflow.run`
/// metadata record `metadata`. `sources` names the output key that feeds each `(node, input)`
/// of this machine: an input whose message is one of the latest that output sent is written as
/// [`TraceEvent::InputFrom`] (the message is in the recording once), any other whole.
pub fn write_run_recording(
    out: &Path,
    robot: &str,
    traces: &[(String, PathBuf)],
    sources: &HashMap<(String, String), String>,
    metadata: BTreeMap<String, String>,
) -> Result<RunRecording, String> {
    let mut w = RecordingWriter::create(out)?;
    w.write_metadata(RUN_METADATA, metadata)?;
    let mut readers = Vec::new();
    for (node, path) in traces {
        let lives: Vec<PathBuf> = (0..)
            .map(|n| life_file(path, n))
            .take_while(|p| p.exists())
            .collect();
        // A node that never started has no file.
        if lives.is_empty() {
            continue;
        }
        readers.push(TraceReader {
            node: node.clone(),
            files: lives.into_iter(),
            r: None,
            stamp: 0,
            stopped: None,
            cut: 0,
        });
    }
    let mut heads: Vec<Option<(u64, Traced)>> = readers.iter_mut().map(TraceReader::next).collect();
    let fed: std::collections::HashSet<&String> = sources.values().collect();
    // Per output key: messages recorded so far, and the latest ones' encodings.
    let mut sent: HashMap<String, (u64, Latest)> = HashMap::new();
    let encoded = |m: &Msg| msgs::codec::encode(m).map_err(|e| e.to_string());
    let mut by_reference = 0u64;
    // The reader of the node that sends on each key.
    let sender: HashMap<String, usize> = sources
        .values()
        .filter_map(|key| {
            let node = key
                .strip_prefix(&format!("forkflow/{robot}/"))?
                .split('/')
                .next()?;
            Some((key.clone(), readers.iter().position(|r| r.node == node)?))
        })
        .collect();
    // Each head input's message, encoded (to look for it among its sender's latest).
    let mut head_bytes: Vec<Option<Vec<u8>>> = vec![None; heads.len()];
    // The k-way merge: the head with the smallest stamp; of equal stamps, an output before a
    // call, then the first node. An input whose message its sender has not written yet, while
    // the sender is not past its stamp, waits for it (a cycle's input, fed one tick later, has
    // the stamp of the pipeline's start); when every head waits, the first goes anyway.
    loop {
        let mut order: Vec<usize> = (0..heads.len()).filter(|&i| heads[i].is_some()).collect();
        if order.is_empty() {
            break;
        }
        order.sort_by_key(|&i| {
            heads[i]
                .as_ref()
                .map(|h| (h.0, matches!(h.1, Traced::Event(_))))
        });
        for &i in &order {
            if let (None, Some((_, Traced::Event(TraceEvent::Input { msg, .. })))) =
                (&head_bytes[i], &heads[i])
            {
                head_bytes[i] = Some(encoded(msg)?);
            }
        }
        let waits = |i: usize| -> bool {
            let Some((stamp, Traced::Event(TraceEvent::Input { input, .. }))) = &heads[i] else {
                return false;
            };
            let Some(key) = sources.get(&(readers[i].node.clone(), input.clone())) else {
                return false;
            };
            let Some(&s) = sender.get(key) else {
                return false;
            };
            let sender_behind = s != i && heads[s].as_ref().is_some_and(|h| h.0 <= *stamp);
            let written = sent.get(key).is_some_and(|(_, latest)| {
                latest
                    .iter()
                    .any(|(_, b)| Some(b) == head_bytes[i].as_ref())
            });
            sender_behind && !written
        };
        let i = order
            .iter()
            .copied()
            .find(|&i| !waits(i))
            .unwrap_or(order[0]);
        head_bytes[i] = None;
        let Some((stamp, t)) = heads[i].take() else {
            break;
        };
        let node = &readers[i].node;
        match &t {
            Traced::Output { output, msg } => {
                let key = format!("forkflow/{robot}/{node}/{output}");
                w.write(&key, msg)?;
                let (n, latest) = sent.entry(key.clone()).or_default();
                if fed.contains(&key) {
                    if latest.len() == REMEMBERED {
                        latest.pop_front();
                    }
                    latest.push_back((*n, encoded(msg)?));
                }
                *n += 1;
            }
            Traced::Event(TraceEvent::Input { input, msg }) => {
                let found = sources
                    .get(&(node.clone(), input.clone()))
                    .and_then(|key| Some((key, sent.get(key)?)))
                    .map(|(key, (_, latest))| -> Result<_, String> {
                        let bytes = encoded(msg)?;
                        Ok(latest
                            .iter()
                            .rev()
                            .find(|(_, b)| *b == bytes)
                            .map(|(index, _)| (key.clone(), *index)))
                    })
                    .transpose()?
                    .flatten();
                let e = match found {
                    Some((key, index)) => {
                        by_reference += 1;
                        TraceEvent::InputFrom {
                            input: input.clone(),
                            key,
                            index,
                        }
                    }
                    None => TraceEvent::Input {
                        input: input.clone(),
                        msg: msg.clone(),
                    },
                };
                w.write_trace(&trace_key(robot, node), &e, stamp)?;
            }
            Traced::Event(e) => w.write_trace(&trace_key(robot, node), e, stamp)?,
        }
        heads[i] = readers[i].next();
    }
    let unfinished = readers
        .iter()
        .filter(|r| r.stopped != Some(true))
        .map(|r| r.node.clone())
        .chain(
            traces
                .iter()
                .filter(|(_, p)| !p.exists())
                .map(|(n, _)| n.clone()),
        )
        .collect();
    let cut = readers
        .iter()
        .filter(|r| r.cut > 0)
        .map(|r| (r.node.clone(), r.cut))
        .collect();
    let (messages, channels, trace_events) = (w.messages(), w.channels(), w.trace_events());
    Ok(RunRecording {
        path: w.finish()?,
        messages,
        channels,
        trace_events,
        unfinished,
        cut,
        by_reference,
    })
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{DriveCmd, DriveStatus, Frame, Header, Odometry, Pose2, Twist2};

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("forkflow-rec-{}-{name}", std::process::id()))
    }

    #[test]
    fn a_recording_reads_back_bit_for_bit() {
        let path = tmp("ok.mcap");
        let mut w = RecordingWriter::create(&path).unwrap();
        let odo = Odometry {
            header: Header::new(50_000_000, 1, Frame::Map),
            pose: Pose2::new(0.1 + 0.2, -1.0 / 3.0, std::f64::consts::PI),
            twist: Twist2 {
                v: 1e-300,
                omega: -0.0,
            },
        };
        let cmd = DriveCmd {
            header: Header::new(50_000_000, 1, Frame::Base),
            v_mps: 0.987_654_321_012_345_6,
            omega_rps: f64::MIN_POSITIVE,
            status: DriveStatus::Tracking,
        };
        w.write("forkflow/r/bridge/pose", &Msg::from(odo)).unwrap();
        w.write("forkflow/r/clmpc/cmd", &Msg::from(cmd)).unwrap();
        let mut scan = msgs::zeroed_box::<msgs::LaserScan>();
        scan.header = Header::new(50_000_000, 1, Frame::Base);
        scan.range_max = 30.0;
        for r in [1.25f32, f32::INFINITY, 0.1 + 0.2] {
            scan.ranges.push(r).unwrap();
        }
        w.write("forkflow/r/bridge/scan", &Msg::Scan(scan.clone()))
            .unwrap();
        w.write("forkflow/r/bridge/pose", &Msg::from(odo)).unwrap();
        assert_eq!((w.messages(), w.channels()), (4, 3));
        assert!(!path.exists(), "the final name appears only when complete");
        w.finish().unwrap();
        let back = read(&path).unwrap();
        assert_eq!(back.len(), 4);
        assert_eq!(
            back[2].msg,
            Msg::Scan(scan),
            "a beam without a return stays `inf`"
        );
        assert_eq!(back[1].key, "forkflow/r/clmpc/cmd");
        assert_eq!(back[1].log_time, 50_000_000);
        match (&back[0].msg, &back[1].msg) {
            (Msg::Odometry(o), Msg::DriveCmd(c)) => {
                assert_eq!(o.pose.x.to_bits(), (0.1f64 + 0.2).to_bits());
                assert_eq!(o.twist.v.to_bits(), 1e-300f64.to_bits());
                assert_eq!(o.twist.omega.to_bits(), (-0.0f64).to_bits());
                assert_eq!(**c, cmd);
            }
            other => panic!("{other:?}"),
        }
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn trace_files_merge_into_a_recording_in_stamp_order() {
        let dir = tmp("traces");
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b, c) = (
            dir.join("a.trace"),
            dir.join("b.trace"),
            dir.join("c.trace"),
        );
        let pose = |ns: u64| {
            Msg::from(Odometry {
                header: Header::new(ns, ns, Frame::Map),
                pose: Pose2::new(ns as f64 * 1e-3, 0.1 + 0.2, -0.0),
                twist: Twist2::default(),
            })
        };
        let cmd = Msg::from(DriveCmd {
            header: Header::new(100, 7, Frame::Base),
            v_mps: 1.0 / 3.0,
            omega_rps: -1e-300,
            status: DriveStatus::Tracking,
        });
        let t = Tracer::open(&a).unwrap();
        t.event(TraceEvent::Start);
        // The first pose b sent (written as a reference to it), then one b never sent.
        t.event(TraceEvent::Input {
            input: "pose".into(),
            msg: pose(50),
        });
        t.event(TraceEvent::Input {
            input: "pose".into(),
            msg: pose(60),
        });
        t.output("cmd", cmd.clone());
        t.event(TraceEvent::Tick);
        t.event(TraceEvent::Stop);
        t.close().unwrap();
        let t = Tracer::open(&b).unwrap();
        t.event(TraceEvent::Start);
        t.output("pose", pose(50));
        t.output("pose", pose(150));
        t.close().unwrap();
        // b was killed while writing: its last frame is cut short (and ignored); its second
        // life has a file of its own and reaches its stop. c never started.
        let mut f = std::fs::OpenOptions::new().append(true).open(&b).unwrap();
        f.write_all(&[200, 0, 0, 0, 1, 2]).unwrap();
        drop(f);
        let t = Tracer::open(&life_file(&b, 1)).unwrap();
        t.event(TraceEvent::Start);
        t.output("pose", pose(200));
        t.event(TraceEvent::Stop);
        t.close().unwrap();
        let out = dir.join("run.mcap");
        let meta = BTreeMap::from([("dataflow".to_string(), "x.yml".to_string())]);
        let sources = HashMap::from([(
            ("a".to_string(), "pose".to_string()),
            "forkflow/r/b/pose".to_string(),
        )]);
        let r = write_run_recording(
            &out,
            "r",
            &[("a".into(), a), ("b".into(), b), ("c".into(), c)],
            &sources,
            meta.clone(),
        )
        .unwrap();
        assert_eq!(r.unfinished, ["c"]);
        assert_eq!(r.cut, [("b".to_string(), 1)]);
        assert_eq!((r.messages, r.trace_events, r.channels), (12, 8, 4));
        assert_eq!(r.by_reference, 1);
        let rec = read_recording(&out).unwrap();
        assert_eq!(rec.metadata[RUN_METADATA], meta);
        let got: Vec<(&str, &Msg)> = rec
            .messages
            .iter()
            .map(|m| (m.key.as_str(), &m.msg))
            .collect();
        assert_eq!(
            got,
            [
                ("forkflow/r/b/pose", &pose(50)),
                ("forkflow/r/a/cmd", &cmd),
                ("forkflow/r/b/pose", &pose(150)),
                ("forkflow/r/b/pose", &pose(200)),
            ]
        );
        // Every entry knows its place in the file.
        let places: Vec<usize> = rec.messages.iter().map(|m| m.index).collect();
        assert_eq!(places, [2, 5, 8, 10]);
        let events: Vec<(&str, &TraceEvent)> = rec
            .traces
            .iter()
            .map(|t| (t.key.as_str(), &t.event))
            .collect();
        assert_eq!(
            rec.traces[6].index, 9,
            "b's second life starts after its first's outputs"
        );
        assert_eq!(
            events,
            [
                ("forkflow/r/@trace/a", &TraceEvent::Start),
                ("forkflow/r/@trace/b", &TraceEvent::Start),
                (
                    "forkflow/r/@trace/a",
                    &TraceEvent::InputFrom {
                        input: "pose".into(),
                        key: "forkflow/r/b/pose".into(),
                        index: 0
                    }
                ),
                (
                    "forkflow/r/@trace/a",
                    &TraceEvent::Input {
                        input: "pose".into(),
                        msg: pose(60)
                    }
                ),
                ("forkflow/r/@trace/a", &TraceEvent::Tick),
                ("forkflow/r/@trace/a", &TraceEvent::Stop),
                ("forkflow/r/@trace/b", &TraceEvent::Start),
                ("forkflow/r/@trace/b", &TraceEvent::Stop),
            ]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn truncated_and_foreign_files_are_refused_plainly() {
        let path = tmp("cut.mcap");
        let mut w = RecordingWriter::create(&path).unwrap();
        for k in 0..200u64 {
            let o = Odometry {
                header: Header::new(k * 50_000_000, k, Frame::Map),
                ..Odometry::default()
            };
            w.write("forkflow/r/bridge/pose", &Msg::from(o)).unwrap();
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = read(&path).unwrap_err();
        assert!(e.contains("cut short or damaged"), "{e}");
        std::fs::write(&path, b"PK\x03\x04 not an mcap file").unwrap();
        let e = read(&path).unwrap_err();
        assert!(e.contains("not an MCAP file"), "{e}");
        // A valid MCAP file of another program.
        let mut other = mcap::WriteOptions::new()
            .profile("ros2")
            .create(BufWriter::new(File::create(&path).unwrap()))
            .unwrap();
        other.finish().unwrap();
        drop(other);
        let e = read(&path).unwrap_err();
        assert!(
            e.contains("not a forkflow recording (profile `ros2`"),
            "{e}"
        );
        let _ = std::fs::remove_file(&path);
    }
}
