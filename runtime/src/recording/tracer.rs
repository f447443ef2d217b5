//! A node's trace file while its run is recorded for replay.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use msgs::Msg;
use serde::{Deserialize, Serialize};

use super::TraceEvent;

/// What a node recorded for replay appends to its trace file: a call its operator got, or a
/// message it sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) enum Traced {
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
