//! Writing a recording: channels, schemas, messages and traces into an MCAP file, renamed into
//! place when complete.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::Encode;
use msgs::Msg;

use super::{
    DIGEST_SCHEMA, Digest, PROFILE, TRACE_SCHEMA, TraceEvent, digested, schema_of, trace_schema,
};
use crate::foxglove_views::{View, Views};

/// Writes a recording.
pub struct RecordingWriter {
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, (u16, u32)>,
    part: PathBuf,
    path: PathBuf,
    messages: u64,
    traced: u64,
    views: Views,
}

impl RecordingWriter {
    /// Starts a recording that will be at `path` once [`finish`](Self::finish)ed.
    pub fn create(path: &Path) -> Result<RecordingWriter, String> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        let file = File::create(&part).map_err(|e| format!("{}: {e}", part.display()))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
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
            views: Views::default(),
        })
    }

    /// Adds one message seen on `key` (`forkflow/<robot>/<node>/<output>`): whole, or as its
    /// [`Digest`] where the replay makes it again ([`digested`]); and what the 3D panel draws of
    /// it, on Foxglove's own channels ([`crate::foxglove_views`]).
    pub fn write(&mut self, key: &str, msg: &Msg) -> Result<(), String> {
        let kind = msg.kind();
        let stamp = msg.header().stamp_ns;
        if digested(kind) {
            let d = Digest::of(msg);
            let data = serde_json::to_vec(&d).map_err(|e| format!("{key}: {e}"))?;
            self.write_json(key, DIGEST_SCHEMA, super::digest_schema, stamp, &data)?;
        } else {
            let data = serde_json::to_vec(msg).map_err(|e| format!("{key}: {e}"))?;
            self.write_json(
                key,
                &format!("forkflow.{kind}"),
                || schema_of(kind),
                stamp,
                &data,
            )?;
        }
        self.messages += 1;
        if let Some((robot, _, _)) = crate::watch::split_key(key) {
            let views = self.views.show(robot, msg.as_ref());
            for (topic, view) in views {
                match view {
                    View::Tf(m) => self.write_view(&topic, stamp, &m),
                    View::Scan(m) => self.write_view(&topic, stamp, &m),
                    View::Path(m) => self.write_view(&topic, stamp, &m),
                    View::Footprint(m) => self.write_view(&topic, stamp, &m),
                    View::Grid(m) => self.write_view(&topic, stamp, &m),
                }?;
            }
        }
        Ok(())
    }

    /// One message of a Foxglove schema (protobuf) on `topic`.
    fn write_view<T: Encode>(&mut self, topic: &str, stamp: u64, m: &T) -> Result<(), String> {
        let Some(schema) = T::get_schema() else {
            return Ok(());
        };
        let mut data = Vec::with_capacity(m.encoded_len().unwrap_or(256));
        m.encode(&mut data).map_err(|e| format!("{topic}: {e}"))?;
        let encoding = T::get_message_encoding();
        self.write_record(
            topic,
            &schema.name,
            &schema.encoding,
            || schema.data.to_vec(),
            &encoding,
            stamp,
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
        self.messages += 1;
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
        self.write_record(
            key,
            schema_name,
            "jsonschema",
            || schema().into_bytes(),
            "json",
            stamp,
            data,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn write_record(
        &mut self,
        key: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: impl FnOnce() -> Vec<u8>,
        message_encoding: &str,
        stamp: u64,
        data: &[u8],
    ) -> Result<(), String> {
        let err = |e: mcap::McapError| format!("{}: {e}", self.part.display());
        let schema = match self.schemas.get(schema_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(schema_name, schema_encoding, &schema())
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
                    .add_channel(schema, key, message_encoding, &BTreeMap::new())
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

    /// forkflow's channels (keys) so far; the 3D panel's are not counted.
    pub fn channels(&self) -> usize {
        self.channels
            .keys()
            .filter(|k| k.starts_with("forkflow/"))
            .count()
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
