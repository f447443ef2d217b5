//! The nodes' trace files merged into the run's recording by the supervisor at the end.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

use msgs::Msg;

use super::tracer::{Traced, life_file};
use super::writer::RecordingWriter;
use super::{RUN_METADATA, TraceEvent, trace_key};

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
    // No frame of ours is longer than a message can be: a longer claim is a damaged file, not
    // a reason to allocate gigabytes.
    let len = u32::from_le_bytes(len) as usize;
    if len > msgs::codec::MAX_MESSAGE_BYTES {
        return None;
    }
    let mut buf = vec![0u8; len];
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
