//! The planner as a dataflow operator. One `path` per FSM `state`: in Avoid (and in Stop, to
//! see when a way opens) it plans from the robot to the mission's goal on the latest grid; in
//! every other state it sends an empty path with status `idle`, so the tracker downstream always
//! gets exactly one path per state and never acts on a stale one.

use flow::{NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use msgs::{
    CostGrid, Frame, Header, Mission, MsgKind, MsgRef, NavState, Odometry, Path, PlanStatus,
    Point2, boxed_copy, zeroed_box,
};

use crate::{DEFAULT_PATH_SPACING_M, PlanRequest, Planner, PlannerParams, fill_path};

/// Ports of the `planner` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "planner",
    summary: "A* on the costmap (eq. 2, section 2.3) toward the goal, in Avoid and Stop; one path per state",
    inputs: &[
        Port::required("grid", MsgKind::Grid),
        Port::required("pose", MsgKind::Odometry),
        Port::required("mission", MsgKind::Mission),
        Port::required("state", MsgKind::FsmState),
    ],
    outputs: &[Port::required("path", MsgKind::Path)],
};

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let params: PlannerParams = ctx.params()?;
    let planner =
        Planner::new(params).map_err(|e| ctx.error(format!("node `{}`: {e}", ctx.id())))?;
    Ok(Box::new(PlannerOp {
        planner,
        grid: None,
        pose: None,
        mission: None,
        seq: 0,
        failures: 0,
    }))
}

struct PlannerOp {
    planner: Planner,
    grid: Option<Box<CostGrid>>,
    pose: Option<Odometry>,
    mission: Option<Mission>,
    seq: u64,
    /// Plans that ended in an error (bad grid, start outside it): sent as `no_path`.
    failures: u64,
}

impl PlannerOp {
    fn plan(&mut self, out: &mut Path) {
        let (Some(grid), Some(pose), Some(mission)) = (&self.grid, &self.pose, &self.mission)
        else {
            out.status = PlanStatus::NoPath;
            return;
        };
        let start = pose.pose.position();
        let direction = msgs::polyline::project(&mission.corridor.centre, start)
            .map(|p| Point2::new(p.heading_rad.cos(), p.heading_rad.sin()))
            .unwrap_or_default();
        let request = PlanRequest {
            start,
            goal: mission.goal,
            direction,
        };
        match self.planner.plan(grid, &request) {
            Ok(result) => {
                out.status = result.status;
                out.expansions = result.expansions;
                out.target = result.target;
                if fill_path(out, result, grid, DEFAULT_PATH_SPACING_M).is_err() {
                    out.points.clear();
                    out.status = PlanStatus::NoPath;
                }
            }
            Err(e) => {
                self.failures += 1;
                out.status = e.status();
            }
        }
    }
}

impl Operator for PlannerOp {
    fn on_input(&mut self, input: &str, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            ("grid", MsgRef::Grid(g)) => match &mut self.grid {
                Some(b) => msgs::copy_into(&mut **b, g),
                None => self.grid = Some(boxed_copy(g)),
            },
            ("pose", MsgRef::Odometry(o)) => self.pose = Some(*o),
            ("mission", MsgRef::Mission(m)) => self.mission = Some(*m),
            ("state", MsgRef::FsmState(s)) => {
                let mut path: Box<Path> = zeroed_box();
                path.header = Header::new(s.header.stamp_ns, self.seq, Frame::Map);
                self.seq += 1;
                if matches!(s.state, NavState::Avoid | NavState::Stop) {
                    self.plan(&mut path);
                }
                out.send("path", path);
            }
            (_, m) => return Err(OpError::unexpected(input, m)),
        }
        Ok(())
    }
}
