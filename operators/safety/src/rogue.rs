//! Fault injection: `constant_cmd`, a "tracker" that drives a fixed v, ω whatever it sees
//! (`dataflows/rogue.yml` puts it in the tracker's place, for the safety layer), and
//! `slow_relay`, a stage that passes drive commands on late by the wall clock (a computer slower
//! than the pace a rehearsal asks, for the pacing of `forkflow run --speed`).

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{DriveCmd, DriveStatus, Header, MsgKind, MsgRef};
use serde::Deserialize;

/// Ports of the `constant_cmd` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "constant_cmd",
    summary: "fault injection: a drive command of fixed v and ω on every pose, blind to everything",
    inputs: &[Port::required("pose", MsgKind::Odometry)],
    outputs: &[Port::required("cmd", MsgKind::DriveCmd)],
};

const POSE: In = SPEC.input_id("pose");
const CMD: Out = SPEC.output_id("cmd");

/// What it drives.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConstantCmdParams {
    /// Speed, m/s. Default 1.0.
    pub v_mps: f64,
    /// Yaw rate, rad/s. Default 0.
    pub omega_rps: f64,
    /// From this pose time on it sends nothing (a tracker that died), s. Default: never.
    pub silent_after_s: Option<f64>,
    /// Stamps its commands this far ahead of the pose, s (a clock ahead). Default 0.
    pub stamp_ahead_s: f64,
}

impl Default for ConstantCmdParams {
    fn default() -> Self {
        Self {
            v_mps: 1.0,
            omega_rps: 0.0,
            silent_after_s: None,
            stamp_ahead_s: 0.0,
        }
    }
}

/// Registers both operators.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
    r.register(SLOW_RELAY, build_relay);
}

/// Ports of the `slow_relay` operator.
pub const SLOW_RELAY: OperatorSpec = OperatorSpec {
    name: "slow_relay",
    summary: "fault injection: passes drive commands on unchanged, each after a wall-clock delay",
    inputs: &[Port::required("cmd", MsgKind::DriveCmd)],
    outputs: &[Port::required("cmd", MsgKind::DriveCmd)],
};

const RELAY_IN: In = SLOW_RELAY.input_id("cmd");
const RELAY_OUT: Out = SLOW_RELAY.output_id("cmd");

/// How late it passes commands on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlowRelayParams {
    /// Wall time it holds each command before sending it on, ms (at most 10 000).
    pub delay_ms: u64,
}

fn build_relay(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: SlowRelayParams = ctx.params()?;
    if p.delay_ms > 10_000 {
        return Err(ctx.error(format!(
            "node `{}`: delay_ms must be at most 10000 (10 s), not {}",
            ctx.id(),
            p.delay_ms
        )));
    }
    Ok(Box::new(SlowRelay {
        delay: std::time::Duration::from_millis(p.delay_ms),
    }))
}

/// Sleeps on every command, then sends it on: what it sends is what it got, only later by the
/// wall clock (never by the graph's), so a lockstep run with it is the run without it, slower.
struct SlowRelay {
    delay: std::time::Duration,
}

impl Operator for SlowRelay {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (RELAY_IN, MsgRef::DriveCmd(c)) => {
                std::thread::sleep(self.delay);
                out.send(RELAY_OUT, *c);
            }
            (_, m) => return Err(SLOW_RELAY.unexpected(input, m)),
        }
        Ok(())
    }
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: ConstantCmdParams = ctx.params()?;
    if !(p.v_mps.is_finite() && p.omega_rps.is_finite() && p.stamp_ahead_s.is_finite()) {
        return Err(ctx.error(format!(
            "node `{}`: v_mps, omega_rps and stamp_ahead_s must be finite",
            ctx.id()
        )));
    }
    Ok(Box::new(ConstantCmd { p, seq: 0 }))
}

struct ConstantCmd {
    p: ConstantCmdParams,
    seq: u64,
}

impl Operator for ConstantCmd {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (POSE, MsgRef::Odometry(o)) => {
                let t = o.header.stamp_ns;
                if self.p.silent_after_s.is_some_and(|s| t as f64 * 1e-9 >= s) {
                    return Ok(());
                }
                let ahead = (self.p.stamp_ahead_s.max(0.0) * 1e9) as u64;
                out.send(
                    CMD,
                    DriveCmd {
                        header: Header::new(t.saturating_add(ahead), self.seq, msgs::Frame::Base),
                        v_mps: self.p.v_mps,
                        omega_rps: self.p.omega_rps,
                        status: DriveStatus::Tracking,
                    },
                );
                self.seq += 1;
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}
