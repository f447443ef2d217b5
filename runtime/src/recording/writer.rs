//! Writing a recording: channels, schemas, messages and traces into an MCAP file, renamed into
//! place when complete.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use msgs::Msg;

use super::{PROFILE, TRACE_SCHEMA, TraceEvent, schema_of, trace_schema};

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
