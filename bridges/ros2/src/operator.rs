//! The `ros2_bridge` operator: each input it is given goes out as its ROS 2 topic; with
//! `scan_in`, a ROS 2 lidar driver's scans come in as its `scan` output. Only the conversion
//! between the graph and the library is here.
//!
//! It decides nothing for the truck: a ROS 2 router that is gone loses the topics, not the run
//! (a failed put is counted), and the publishing is a background thread's; a scan taken from ROS 2 goes through the stack's own checks like
//! any other.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use forklift::clock::ClockSync;
use msgs::{MsgKind, MsgRef};

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError, sync_channel};

use crate::bridge::{RosNode, RosPublisher, ScanIn};
use crate::convert::{self, Frames};
use crate::params::{Ros2Config, Ros2Params};
use crate::rmw;

/// Ports of `ros2_bridge`.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "ros2_bridge",
    summary: "the stack as a ROS 2 node over rmw_zenoh: scan, odometry, path, cmd_vel, costmap, tf and state out; a ROS 2 scan in",
    inputs: &[
        Port::optional("scan", MsgKind::Scan),
        Port::optional("pose", MsgKind::Odometry),
        Port::optional("path", MsgKind::Path),
        Port::optional("cmd", MsgKind::DriveCmd),
        Port::optional("grid", MsgKind::Grid),
        Port::optional("state", MsgKind::FsmState),
        Port::optional("clock", MsgKind::Odometry),
    ],
    outputs: &[Port::optional("scan", MsgKind::Scan)],
};

const SCAN: In = SPEC.input_id("scan");
const POSE: In = SPEC.input_id("pose");
const PATH: In = SPEC.input_id("path");
const CMD: In = SPEC.input_id("cmd");
const GRID: In = SPEC.input_id("grid");
const STATE: In = SPEC.input_id("state");
const CLOCK: In = SPEC.input_id("clock");
const SCAN_OUT: Out = SPEC.output_id("scan");

/// Registers `ros2_bridge`: it opens a zenoh session, so `forkflow check` checks its parameters
/// instead.
pub fn register(r: &mut Registry) {
    r.register_io(SPEC, build, check);
}

fn config(ctx: &NodeContext<'_>) -> Result<Ros2Config, flow::Diagnostic> {
    let p: Ros2Params = ctx.params()?;
    p.config(ctx.dataflow.robot())
        .map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))
}

fn check(ctx: &NodeContext<'_>) -> Result<(), flow::Diagnostic> {
    config(ctx).map(drop)
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let cfg = config(ctx)?;
    Ros2Bridge::open(&cfg)
        .map(|b| Box::new(b) as Box<dyn Operator>)
        .map_err(|e| {
            ctx.error(format!(
                "node `{}`: ROS 2 router at {}: {e}",
                ctx.id(),
                cfg.session.connect.join(", ")
            ))
        })
}

/// The publishers, one per topic.
struct Publishers {
    scan: RosPublisher,
    pose: RosPublisher,
    path: RosPublisher,
    cmd: RosPublisher,
    grid: RosPublisher,
    state: RosPublisher,
    tf: RosPublisher,
}

impl Publishers {
    /// Converts, encodes and puts one of the stack's messages (on the publishing thread).
    fn publish(&mut self, msg: &msgs::Msg, f: &Frames) -> Result<(), String> {
        match msg.as_ref() {
            MsgRef::Scan(s) => self.scan.put(&convert::scan(s, f)).and_then(|()| {
                self.tf.put(&crate::cdr::TfMessage {
                    transforms: vec![convert::mount_tf(s, f)],
                })
            }),
            MsgRef::Odometry(o) => {
                let tf =
                    convert::transform(o.header.stamp_ns, f.of(o.header.frame), &f.base, o.pose);
                self.pose.put(&convert::odometry(o, f)).and_then(|()| {
                    self.tf.put(&crate::cdr::TfMessage {
                        transforms: vec![tf],
                    })
                })
            }
            MsgRef::Path(m) => self.path.put(&convert::path(m, f)),
            MsgRef::DriveCmd(c) => self.cmd.put(&convert::twist(c)),
            MsgRef::Grid(g) => self.grid.put(&convert::occupancy(g, f)),
            MsgRef::FsmState(s) => self.state.put(&convert::state(s)),
            _ => Ok(()),
        }
    }
}

/// Messages waiting for the publishing thread at most; past that they are dropped and counted
/// (the ROS 2 side loses them, the stack nothing).
pub const PUBLISH_QUEUE: usize = 64;

/// The bridge. The stack's messages are handed to a thread of its own that converts, encodes
/// and puts them at background priority ([`runtime::background_thread`]): the control loop's
/// processes never wait for ROS 2.
pub struct Ros2Bridge {
    /// Kept open: the session and the node's token (the publishers' are the thread's).
    _node: RosNode,
    to_publish: Option<SyncSender<msgs::Msg>>,
    publishing: Option<std::thread::JoinHandle<()>>,
    failed_puts: Arc<AtomicU64>,
    queue_full: u64,
    scan_in: Option<ScanIn>,
    mount: msgs::Pose2,
    clock: Option<ClockSync>,
    seq: u64,
    rejected: u64,
}

impl Ros2Bridge {
    /// Connects, announces the node and every topic.
    pub fn open(cfg: &Ros2Config) -> Result<Self, String> {
        let mut node = RosNode::open(cfg)?;
        let t = &cfg.topics;
        let mut publishers = Publishers {
            scan: node.publisher(&t.scan, &rmw::LASER_SCAN)?,
            pose: node.publisher(&t.pose, &rmw::ODOMETRY)?,
            path: node.publisher(&t.path, &rmw::PATH)?,
            cmd: node.publisher(&t.cmd, &rmw::TWIST)?,
            grid: node.publisher(&t.grid, &rmw::OCCUPANCY_GRID)?,
            state: node.publisher(&t.state, &rmw::STRING)?,
            tf: node.publisher(&t.tf, &rmw::TF_MESSAGE)?,
        };
        let scan_in = match &cfg.scan_in {
            Some(topic) => Some(node.scan_subscription(topic)?),
            None => None,
        };
        let (tx, rx) = sync_channel::<msgs::Msg>(PUBLISH_QUEUE);
        let failed_puts = Arc::new(AtomicU64::new(0));
        let failed = failed_puts.clone();
        let frames = cfg.frames.clone();
        let publishing = std::thread::Builder::new()
            .name("ros2-publish".into())
            .spawn(move || {
                runtime::background_thread();
                for msg in rx {
                    if let Err(e) = publishers.publish(&msg, &frames)
                        && failed.fetch_add(1, Ordering::Relaxed) == 0
                    {
                        eprintln!("ros2_bridge: a message could not go out ({e}); further ones are counted");
                    }
                }
            })
            .map_err(|e| format!("the publishing thread: {e}"))?;
        Ok(Self {
            _node: node,
            to_publish: Some(tx),
            publishing: Some(publishing),
            failed_puts,
            queue_full: 0,
            scan_in,
            mount: cfg.scan_in_mount,
            clock: None,
            seq: 0,
            rejected: 0,
        })
    }

    fn hand_over(&mut self, msg: MsgRef<'_>) {
        let Some(tx) = &self.to_publish else { return };
        if let Err(TrySendError::Full(_)) = tx.try_send(msg.to_owned()) {
            if self.queue_full == 0 {
                eprintln!(
                    "ros2_bridge: the publishing thread is behind: messages dropped (counted)"
                );
            }
            self.queue_full += 1;
        }
    }
}

impl Drop for Ros2Bridge {
    fn drop(&mut self) {
        // What was handed over goes out before the session closes.
        drop(self.to_publish.take());
        if let Some(t) = self.publishing.take() {
            let _ = t.join();
        }
    }
}

impl Operator for Ros2Bridge {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (SCAN, MsgRef::Scan(_))
            | (POSE, MsgRef::Odometry(_))
            | (PATH, MsgRef::Path(_))
            | (CMD, MsgRef::DriveCmd(_))
            | (GRID, MsgRef::Grid(_))
            | (STATE, MsgRef::FsmState(_)) => self.hand_over(msg),
            (CLOCK, MsgRef::Odometry(o)) => {
                self.clock
                    .get_or_insert_with(ClockSync::new)
                    .observe(std::time::Instant::now(), o.header.stamp_ns);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }

    /// Publishing only, it feeds no node: off the loop. Taking a driver's scans (`scan_in`), it
    /// is the stack's scan source, and stays on it.
    fn runs_in_background(&self) -> bool {
        self.scan_in.is_none()
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let Some(scan_in) = &self.scan_in else {
            return Ok(());
        };
        while let Some(ros) = scan_in.try_recv() {
            // With the drive's clock wired, the scan is stamped on it at arrival (as the SICK
            // driver stamps its scans); without, the ROS stamp stands.
            let stamp = match &mut self.clock {
                Some(c) => match c.stamp(std::time::Instant::now()) {
                    Some(ns) => Some(ns),
                    // The drive's clock not heard yet: no stamp to give the scan.
                    None => {
                        self.rejected += 1;
                        continue;
                    }
                },
                None => None,
            };
            match convert::from_ros_scan(&ros, self.mount, stamp, self.seq) {
                Ok(scan) => {
                    self.seq += 1;
                    out.send(SCAN_OUT, scan);
                }
                Err(_) => self.rejected += 1,
            }
        }
        Ok(())
    }

    /// Dropped: samples on the scan topic of another type, malformed, or past a full queue;
    /// messages the publishing thread was too far behind to take, and puts that failed;
    /// rejected: scans that are not a scan's geometry or time.
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            dropped: self.scan_in.as_ref().map_or(0, |s| s.counts.dropped())
                + self.queue_full
                + self.failed_puts.load(Ordering::Relaxed),
            rejected: self.rejected,
            ..flow::Counters::default()
        }
    }
}
