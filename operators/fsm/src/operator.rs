//! The state machine as a dataflow operator. It steps once per costmap `grid` (the freshest
//! view of the way ahead) and sends one `state` per step.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{DriveStatus, LocalizationState, Mission, MsgKind, MsgRef, Odometry, PlanStatus};

use crate::{Fsm, FsmInput, FsmParams, Localization, Stamped, path_ahead};

/// Ports of the `fsm` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "fsm",
    summary: "Rotate / Move / Avoid / Stop / Arrived (section 4.2.3), and Forks, one state per grid",
    inputs: &[
        Port::required("pose", MsgKind::Odometry),
        Port::required("mission", MsgKind::Mission),
        Port::required("grid", MsgKind::Grid),
        Port::optional("path", MsgKind::Path),
        Port::optional("cmd", MsgKind::DriveCmd),
        Port::optional("forks", MsgKind::Forks),
        Port::optional("localization", MsgKind::Localization),
    ],
    outputs: &[Port::required("state", MsgKind::FsmState)],
};

const POSE: In = SPEC.input_id("pose");
const MISSION: In = SPEC.input_id("mission");
const GRID: In = SPEC.input_id("grid");
const PATH: In = SPEC.input_id("path");
const CMD: In = SPEC.input_id("cmd");
const FORKS: In = SPEC.input_id("forks");
const LOCALIZATION: In = SPEC.input_id("localization");
const STATE: Out = SPEC.output_id("state");

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let params: FsmParams = ctx.params()?;
    let fsm = Fsm::new(params).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(FsmOp {
        fsm,
        pose: None,
        mission: None,
        plan: None,
        turn_first: None,
        drive: None,
        forks: None,
        localization: None,
        seq: 0,
    }))
}

struct FsmOp {
    fsm: Fsm,
    pose: Option<Odometry>,
    mission: Option<Mission>,
    plan: Option<Stamped<PlanStatus>>,
    turn_first: Option<f64>,
    drive: Option<Stamped<DriveStatus>>,
    forks: Option<Stamped<bool>>,
    localization: Option<Stamped<Localization>>,
    seq: u64,
}

impl Operator for FsmOp {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (POSE, MsgRef::Odometry(o)) => self.pose = Some(*o),
            (MISSION, MsgRef::Mission(m)) => self.mission = Some(*m),
            (PATH, MsgRef::Path(p)) => {
                if p.status != PlanStatus::Idle {
                    self.plan = Some(Stamped::new(p.status, p.header.stamp_ns));
                    self.turn_first = p.turn_first.then_some(p.turn_yaw_rad);
                }
            }
            (CMD, MsgRef::DriveCmd(c)) => {
                self.drive = Some(Stamped::new(c.status, c.header.stamp_ns))
            }
            (FORKS, MsgRef::Forks(f)) => {
                self.forks = Some(Stamped::new(f.lifted == 1, f.header.stamp_ns))
            }
            (LOCALIZATION, MsgRef::Localization(l)) => {
                let value = Localization {
                    lost: l.state == LocalizationState::Lost,
                    quality: l.quality,
                    poor_for_s: l.poor_for_s,
                };
                self.localization = Some(Stamped::new(value, l.header.stamp_ns));
            }
            (GRID, MsgRef::Grid(grid)) => {
                let Some(pose) = self.pose else { return Ok(()) };
                let ahead = match &self.mission {
                    Some(m) => path_ahead(grid, m, pose.pose.position(), self.fsm.params()),
                    None => crate::PathAhead::UNKNOWN,
                };
                let input = FsmInput {
                    stamp_ns: grid.header.stamp_ns.max(pose.header.stamp_ns),
                    pose: pose.pose,
                    speed_mps: pose.twist.v,
                    mission: self.mission.as_ref(),
                    ahead,
                    plan: self.plan,
                    turn_first: self.turn_first,
                    drive: self.drive,
                    forks: self.forks,
                    localization: self.localization,
                };
                let o = self.fsm.step(&input);
                let mut state = o.to_msg(self.seq);
                // The message carries the stamp of the step that produced it; `since` is in the cause.
                state.header.stamp_ns = input.stamp_ns;
                self.seq += 1;
                out.send(STATE, state);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}
