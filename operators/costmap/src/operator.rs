//! The costmap as a dataflow operator: one `grid` per lidar `points` message, rolled to the
//! latest `pose`, with the mission's corridor as virtual walls and its load state choosing the
//! inflation radius.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{CostGrid, Mission, MsgKind, MsgRef, Odometry, zeroed_box};

use crate::{Costmap, CostmapParams, UpdateInput};

/// Ports of the `costmap` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "costmap",
    summary: "obstacle (lidar, ray clearing), corridor (virtual walls) and inflation (eq. 1) layers; one grid per scan",
    inputs: &[
        Port::required("points", MsgKind::Points),
        Port::required("pose", MsgKind::Odometry),
        Port::optional("mission", MsgKind::Mission),
    ],
    outputs: &[Port::required("grid", MsgKind::Grid)],
};

const POINTS: In = SPEC.input_id("points");
const POSE: In = SPEC.input_id("pose");
const MISSION: In = SPEC.input_id("mission");
const GRID: Out = SPEC.output_id("grid");

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let params: CostmapParams = ctx.params()?;
    let costmap =
        Costmap::new(params).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(CostmapOp {
        costmap,
        pose: None,
        mission: None,
        rejected: 0,
    }))
}

struct CostmapOp {
    costmap: Costmap,
    pose: Option<Odometry>,
    mission: Option<Mission>,
    /// Inputs refused (non-finite pose or points): dropped and counted, the last grid stands.
    rejected: u64,
}

impl Operator for CostmapOp {
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            rejected: self.rejected,
            ..flow::Counters::default()
        }
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (POSE, MsgRef::Odometry(o)) => self.pose = Some(*o),
            (MISSION, MsgRef::Mission(m)) => self.mission = Some(*m),
            (POINTS, MsgRef::Points(p)) => {
                let Some(pose) = self.pose else { return Ok(()) };
                let corridor = self.mission.as_ref().map(|m| &m.corridor);
                let loaded = self.mission.is_some_and(|m| m.loaded);
                let input = UpdateInput::from_points(p, pose.pose, corridor, loaded);
                if self.costmap.update(&input).is_err() {
                    self.rejected += 1;
                    return Ok(());
                }
                let mut grid: Box<CostGrid> = zeroed_box();
                self.costmap.write_grid(&mut grid);
                out.send(GRID, grid);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}
