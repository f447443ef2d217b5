//! The planner as a dataflow operator. One `path` per FSM `state`: in Avoid (and in Stop, to
//! see when a way opens) it plans from the robot to the mission's goal on the latest grid —
//! with the forklift's footprint where the cell path cannot be followed ([`crate::pose`]); in
//! Recover it sends the back-out path (the driven path, from the robot back along it); in
//! every other state it sends an empty path with status `idle`, so the tracker downstream always
//! gets exactly one path per state and never acts on a stale one.
//!
//! A path is kept while it stays good — the robot within [`HOLD_DEVIATION_M`] of it, every cell
//! ahead still below the threshold, at least [`REPLAN_REMAINING_M`] of it left (or it ends at the
//! goal) — and re-sent with the new stamp: the tracker then follows one steady path over its
//! horizon instead of one that starts anew under the robot every cycle (the paper's point about
//! paths that fluctuate over the CLMPC horizon, section 4.2.2). A new plan starts with a short
//! lead-in along the robot's heading ([`LEAD_IN_M`]), so it leaves the robot tangent to where it
//! is going.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{CostGrid, Frame, Header, Mission, MsgKind, MsgRef, Odometry, Path, zeroed_box};

use crate::replan::{Known, LocalPlanner, ReplanPolicy};
use crate::{Planner, PlannerParams};

/// Ports of the `planner` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "planner",
    summary: "A* on the costmap (eq. 2, section 2.3) toward the goal, footprint-checked, in Avoid and Stop; the back-out path in Recover; one path per state",
    inputs: &[
        Port::required("grid", MsgKind::Grid),
        Port::required("pose", MsgKind::Odometry),
        Port::required("mission", MsgKind::Mission),
        Port::required("state", MsgKind::FsmState),
    ],
    outputs: &[Port::required("path", MsgKind::Path)],
};

const GRID: In = SPEC.input_id("grid");
const POSE: In = SPEC.input_id("pose");
const MISSION: In = SPEC.input_id("mission");
const STATE: In = SPEC.input_id("state");
const PATH: Out = SPEC.output_id("path");

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let params: PlannerParams = ctx.params()?;
    let planner =
        Planner::new(params).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(PlannerOp {
        planner: LocalPlanner::new(planner, ReplanPolicy::default()),
        grid: None,
        pose: None,
        mission: None,
        seq: 0,
    }))
}

struct PlannerOp {
    planner: LocalPlanner,
    grid: Option<Box<CostGrid>>,
    pose: Option<Odometry>,
    mission: Option<Mission>,
    seq: u64,
}

impl Operator for PlannerOp {
    /// Plans that ended in an error (a grid it cannot plan on, a start outside it) count as
    /// refused inputs.
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            rejected: self.planner.failures(),
            ..flow::Counters::default()
        }
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (GRID, MsgRef::Grid(g)) => msgs::keep_latest(&mut self.grid, g),
            (POSE, MsgRef::Odometry(o)) => self.pose = Some(*o),
            (MISSION, MsgRef::Mission(m)) => self.mission = Some(*m),
            (STATE, MsgRef::FsmState(s)) => {
                let mut path: Box<Path> = zeroed_box();
                path.header = Header::new(s.header.stamp_ns, self.seq, Frame::Map);
                self.seq += 1;
                let known = Known {
                    grid: self.grid.as_deref(),
                    pose: self.pose.as_ref(),
                    mission: self.mission.as_ref(),
                };
                self.planner.on_state(s.state, &known, &mut path);
                out.send(PATH, path);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}
