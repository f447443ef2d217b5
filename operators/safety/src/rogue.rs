//! Fault injection for the safety layer: `constant_cmd`, a "tracker" that drives a fixed v, ω
//! whatever it sees (`dataflows/rogue.yml` puts it in the tracker's place).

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

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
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
