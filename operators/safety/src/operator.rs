//! The safety layer as a dataflow operator (`safety`): between the tracker and the bridge, so
//! that the bridge's `cmd` is its. It keeps the latest odometry, scan and load state; each
//! tracker command is decided by the [`Guard`] and passed on (with a `status`); a scan that shows
//! a return in the protective field of the motion last passed on sends a zero at once, and so does
//! the drive's emergency stop (`estop`, from the bridge), which holds until it is reset.
//!
//! Its inputs are named so that, in the lockstep executor, a tick's odometry, scan and forks
//! reach it before that tick's `tracker` command (inputs are delivered by name).

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{
    DriveCmd, DriveStatus, Header, LaserScan, MsgKind, MsgRef, Odometry, Point2, SafetyAction,
    SafetyStatus, Twist2,
};

use crate::{Decision, Guard, SafetyParams, Situation, sees, to_body_points};
use forklift::estop::Latch;

/// Ports of the `safety` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "safety",
    summary: "independent safety layer: protective and warning fields on the raw scan, drive limits, a latched stop; the bridge's command",
    inputs: &[
        Port::required("odom", MsgKind::Odometry),
        Port::required("scan", MsgKind::Scan),
        Port::optional("forks", MsgKind::Forks),
        Port::optional("estop", MsgKind::EmergencyStop),
        Port::required("tracker", MsgKind::DriveCmd),
    ],
    outputs: &[
        Port::required("cmd", MsgKind::DriveCmd),
        Port::optional("status", MsgKind::Safety),
    ],
};

const ODOM: In = SPEC.input_id("odom");
const SCAN: In = SPEC.input_id("scan");
const FORKS: In = SPEC.input_id("forks");
const ESTOP: In = SPEC.input_id("estop");
const TRACKER: In = SPEC.input_id("tracker");
const CMD: Out = SPEC.output_id("cmd");
const STATUS: Out = SPEC.output_id("status");

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: SafetyParams = ctx.params()?;
    let guard = Guard::new(p).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(SafetyOp::new(guard)))
}

/// The operator around a [`Guard`].
pub struct SafetyOp {
    guard: Guard,
    odom: Option<Odometry>,
    scan: Option<Box<LaserScan>>,
    points: Vec<Point2>,
    beams: msgs::BeamDirections,
    /// Unknown until the bridge says: taken as loaded (the larger field).
    loaded: Option<bool>,
    seq: u64,
}

impl SafetyOp {
    /// The operator deciding with `guard`.
    pub fn new(guard: Guard) -> Self {
        Self {
            guard,
            odom: None,
            scan: None,
            points: Vec::new(),
            beams: msgs::BeamDirections::default(),
            loaded: None,
            seq: 0,
        }
    }

    fn loaded(&self) -> bool {
        self.loaded.unwrap_or(true)
    }

    fn send(
        &mut self,
        header: Header,
        asked: Twist2,
        d: Decision,
        status: DriveStatus,
        out: &mut Outputs,
    ) {
        let cmd = DriveCmd {
            header,
            v_mps: d.out.v,
            omega_rps: d.out.omega,
            status: if d.action == SafetyAction::Stopped {
                DriveStatus::Stopped
            } else {
                status
            },
        };
        out.send(CMD, cmd);
        self.report(header, asked, d, out);
    }

    /// The status of decision `d` on `asked`, without a command.
    fn report(&mut self, header: Header, asked: Twist2, d: Decision, out: &mut Outputs) {
        if out.has(STATUS) {
            out.send(
                STATUS,
                SafetyStatus {
                    header: Header::new(header.stamp_ns, self.seq, header.frame),
                    action: d.action,
                    reason: d.reason,
                    v_in_mps: asked.v,
                    omega_in_rps: asked.omega,
                    v_out_mps: d.out.v,
                    omega_out_rps: d.out.omega,
                    field_m: d.field_m,
                    stops: self.guard.stops(),
                    caps: self.guard.caps(),
                },
            );
        }
        self.seq += 1;
    }
}

/// What the guard is told: the latest odometry, scan (its returns in `points`) and load state.
fn situation<'a>(
    odom: Option<Odometry>,
    scan: Option<&'a LaserScan>,
    points: &'a [Point2],
    loaded: bool,
    now_ns: u64,
    cmd: Twist2,
) -> Situation<'a> {
    Situation {
        now_ns,
        cmd,
        measured: odom.map(|o| o.twist),
        scan: scan.map(|s| (points, s.header.stamp_ns)),
        odom_ns: odom.map(|o| o.header.stamp_ns),
        loaded,
        sees: None,
    }
}

impl Operator for SafetyOp {
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            stops: self.guard.stops(),
            caps: self.guard.caps(),
            ..flow::Counters::default()
        }
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (ODOM, MsgRef::Odometry(o)) => self.odom = Some(*o),
            (FORKS, MsgRef::Forks(f)) => self.loaded = Some(f.loaded == 1),
            (ESTOP, MsgRef::EmergencyStop(e)) => {
                let now = e.header.stamp_ns;
                let was = self.guard.emergency_latch();
                let latch = self.guard.emergency(now, e.engaged == 1, e.reset == 1);
                // Engaged: zero now, not at the next command.
                if latch == Latch::Engaged && was != Latch::Engaged {
                    let asked = self.guard.last_out().unwrap_or_default();
                    let d = self.guard.emergency_now(now);
                    let header = Header::new(now, self.seq, msgs::Frame::Base);
                    self.send(header, asked, d, DriveStatus::Stopped, out);
                }
            }
            (SCAN, MsgRef::Scan(s)) => {
                let body = self.guard.params().footprint(self.loaded());
                let padding = self.guard.params().padding_m;
                to_body_points(s, &mut self.beams, body, padding, &mut self.points);
                msgs::keep_latest(&mut self.scan, s);
                let now = s.header.stamp_ns;
                // A tracker that has fallen silent: said on every scan until it speaks again. No
                // command is made up for it: the bridge's watchdog zeroes the drive (a zero
                // stamped now would also answer a paced world's wait for the stack, which would
                // then step on without the tracker's late command, and never get it in time).
                let last = self.guard.last_out().unwrap_or_default();
                if let Some(d) = self.guard.silent_now(now) {
                    let header = Header::new(now, self.seq, msgs::Frame::Base);
                    self.report(header, last, d, out);
                    return Ok(());
                }
                // Between commands: a return in the field of the motion last passed on stops
                // the truck now, not at the next command.
                if let Some(last) = self.guard.last_out()
                    && last != Twist2::default()
                {
                    let loaded = self.loaded();
                    let sit = situation(
                        self.odom,
                        self.scan.as_deref(),
                        &self.points,
                        loaded,
                        now,
                        last,
                    );
                    let (hit, reach) = self.guard.intrudes(&sit, last);
                    if hit {
                        let d = self.guard.stop_now(now, reach);
                        let header = Header::new(now, self.seq, msgs::Frame::Base);
                        self.send(header, last, d, DriveStatus::Stopped, out);
                    }
                }
            }
            (TRACKER, MsgRef::DriveCmd(c)) => {
                let asked = Twist2 {
                    v: c.v_mps,
                    omega: c.omega_rps,
                };
                let loaded = self.loaded();
                let scan = self.scan.as_deref();
                let see = |p: Point2| scan.is_some_and(|s| sees(s, p));
                let mut sit = situation(
                    self.odom,
                    scan,
                    &self.points,
                    loaded,
                    c.header.stamp_ns,
                    asked,
                );
                sit.sees = Some(&see);
                let d = self.guard.decide(&sit);
                self.send(c.header, asked, d, c.status, out);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}
