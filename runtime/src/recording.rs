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

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use msgs::{Msg, MsgKind};

/// The MCAP profile of a forkflow recording.
pub const PROFILE: &str = "forkflow";

/// Writes a recording.
pub struct RecordingWriter {
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<MsgKind, u16>,
    channels: HashMap<String, (u16, u32)>,
    part: PathBuf,
    path: PathBuf,
    messages: u64,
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
        })
    }

    /// Adds one message seen on `key`.
    pub fn write(&mut self, key: &str, msg: &Msg) -> Result<(), String> {
        let kind = msg.kind();
        let err = |e: mcap::McapError| format!("{}: {e}", self.part.display());
        let schema = match self.schemas.get(&kind) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(
                        &format!("forkflow.{kind}"),
                        "jsonschema",
                        schema_of(kind).as_bytes(),
                    )
                    .map_err(err)?;
                self.schemas.insert(kind, id);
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
        let data = serde_json::to_vec(msg).map_err(|e| format!("{key}: {e}"))?;
        let stamp = msg.header().stamp_ns;
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: seq,
                    log_time: stamp,
                    publish_time: stamp,
                },
                &data,
            )
            .map_err(|e| format!("{}: {e}", self.part.display()))?;
        self.channels
            .insert(key.to_string(), (channel, seq.wrapping_add(1)));
        self.messages += 1;
        Ok(())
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

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Its key (the channel's topic).
    pub key: String,
    /// Its log time (its stamp), ns.
    pub log_time: u64,
    /// The message.
    pub msg: Msg,
}

/// Reads a whole recording, in file order. A file that is not MCAP, is cut short, or is MCAP
/// but not a forkflow recording is refused with a message that says which.
pub fn read(path: &Path) -> Result<Vec<Recorded>, String> {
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
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| format!("{where_}: not an MCAP file ({e})"))?;
    let mut out = Vec::new();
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
        let msg: Msg = serde_json::from_slice(&m.data).map_err(|e| {
            format!(
                "{where_}: message {} on `{}` does not decode as `{schema}`: {e}",
                m.sequence, m.channel.topic
            )
        })?;
        out.push(Recorded {
            key: m.channel.topic.clone(),
            log_time: m.log_time,
            msg,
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
