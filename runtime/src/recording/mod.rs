//! Recordings of a graph's outputs as MCAP files (the log format Foxglove and most robotics tools
//! open): `forkflow record`, `forkflow sim --record`, `forkflow replay`.
//!
//! Layout: the header's profile is `forkflow`; one channel per key
//! (`forkflow/<robot>/<node>/<output>`), with the schema `forkflow.<type>` (JSON Schema); each
//! message is the JSON of [`msgs::Msg`] (`{"Odometry": {…}}`: the type's name, then its fields),
//! which a viewer decodes and plots as is and which reads back into the same message bit for bit
//! (floating-point numbers are written in their shortest round-tripping form). Log and publish
//! times are the messages' own stamps (graph time, ns), so a recording is on the graph's clock.
//! The obstacle points, which a replay makes again, are recorded as their [`Digest`] only
//! ([`digested`]). Beside forkflow's channels, the 3D panel's in Foxglove's own schemas
//! (protobuf, [`crate::foxglove_views`]), which a reader skips: a recording opens as a scene.
//! Chunks are zstd-compressed (LZ4 ones are read too). The file is written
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

use msgs::{Msg, MsgKind};
use serde::{Deserialize, Serialize};

mod merge;
mod reader;
mod tracer;
mod writer;

pub use merge::{RunRecording, write_run_recording};
pub use reader::{Recorded, Recording, TraceEntry, read, read_recording, recording_from_bytes};
pub use tracer::{Tracer, life_file};
pub use writer::RecordingWriter;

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

/// The JSON Schema of a trace channel.
fn trace_schema() -> String {
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "forkflow trace event",
        "description": "One call a node's operator got: \"Start\", \"Tick\", \"Stop\", or {\"Input\": {\"input\": name, \"msg\": message}}.",
    })
    .to_string()
}

/// The schema of a channel whose messages are recorded as their [`Digest`]s.
pub const DIGEST_SCHEMA: &str = "forkflow.digest";

/// Whether messages of `kind` are recorded as [`Digest`]s rather than whole: the lidar stage's
/// obstacle points, which a replay makes again from the scan and the pose (and checks against the
/// digest) — whole, they were three quarters of a recording.
pub fn digested(kind: MsgKind) -> bool {
    kind == MsgKind::Points
}

/// A message recorded by what identifies it: its type and header, and the xxh3-64 hash of its
/// encoding ([`msgs::codec::encode`]), against which a replay checks the one it makes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Digest {
    /// The message's type, as dataflow files name it.
    pub kind: String,
    /// Its header.
    pub header: msgs::Header,
    /// xxh3-64 of its encoding, 16 hexadecimal digits.
    pub xxh3: String,
}

impl Digest {
    /// `msg`'s digest.
    pub fn of(msg: &Msg) -> Digest {
        Digest {
            kind: msg.kind().name().to_string(),
            header: *msg.header(),
            xxh3: format!("{:016x}", hash_of(msg)),
        }
    }

    /// Whether `msg` is the message this is the digest of.
    pub fn matches(&self, msg: &Msg) -> bool {
        self.kind == msg.kind().name() && self.xxh3 == format!("{:016x}", hash_of(msg))
    }
}

fn hash_of(msg: &Msg) -> u64 {
    xxhash_rust::xxh3::xxh3_64(&msgs::codec::encode(msg).unwrap_or_default())
}

/// The JSON Schema of a digest channel.
fn digest_schema() -> String {
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "forkflow digest",
        "description": "A message recorded by its type, header and the xxh3-64 of its encoding (a replay makes it again and checks it).",
        "type": "object",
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

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{DriveCmd, DriveStatus, Frame, Header, Odometry, Pose2, Twist2};
    use std::collections::{BTreeMap, HashMap};
    use std::fs::File;
    use std::io::{BufWriter, Write};
    use std::path::PathBuf;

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

    /// Obstacle points go in as their digest (type, header, xxh3 of the encoding), which knows
    /// the points it was made of and no others; the pose and the scan also go out on Foxglove's
    /// channels, which a reader of the recording skips.
    #[test]
    fn points_are_recorded_as_their_digest_and_the_3d_panels_channels_are_skipped() {
        let path = tmp("digest.mcap");
        let mut w = RecordingWriter::create(&path).unwrap();
        let mut pts = msgs::zeroed_box::<msgs::ObstaclePoints>();
        pts.header = Header::new(100_000_000, 2, Frame::Map);
        pts.hits.push(msgs::Point2::new(1.0, 2.0)).unwrap();
        let points = Msg::Points(pts.clone());
        w.write("forkflow/r/lidar/points", &points).unwrap();
        let odo = Odometry {
            header: Header::new(100_000_000, 2, Frame::Map),
            pose: Pose2::new(1.0, 0.0, 0.0),
            twist: Twist2::default(),
        };
        w.write("forkflow/r/bridge/pose", &Msg::from(odo)).unwrap();
        // Two forkflow messages on two forkflow channels (the panel's /tf not counted).
        assert_eq!((w.messages(), w.channels()), (2, 2));
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            text.contains("foxglove.FrameTransform"),
            "the panel's /tf is in the file"
        );
        let back = read(&path).unwrap();
        assert_eq!(back.len(), 2);
        let d = back[0].digest.as_ref().expect("points are a digest");
        assert_eq!(d.kind, "points");
        assert_eq!(back[0].msg.header(), &pts.header);
        assert!(back[0].is(&points));
        let mut other = pts.clone();
        other.hits[0].x = 1.0 + f64::EPSILON;
        assert!(
            !back[0].is(&Msg::Points(other)),
            "one bit off is another message"
        );
        assert!(back[1].digest.is_none() && back[1].is(&Msg::from(odo)));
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
