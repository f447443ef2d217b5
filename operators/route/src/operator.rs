//! The route as a dataflow operator (`route`): the [`Executive`]'s inputs from the messages
//! (`pose`, `state`, `forks`, and a fleet manager's `orders`, checked against the map), its
//! actions out as messages (`mission`, `forks`, `progress`) and log lines on stderr. Every
//! decision is the executive's; see [`Executive`] for what it does.
//!
//! Under a fleet manager its orders come on `orders` and its progress goes out on `progress`,
//! whoever carries them (a `fleet_link` node over zenoh, or the in-process fleet's link).

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{MsgKind, MsgRef};

use roadmap::RoadMap;
use roadmap::orders::Orders;

use crate::{Action, Executive, ForksReport, FsmReport, Pose};

pub use crate::executive::{FORKS_TIMEOUT_S, STILL_MPS};
pub use crate::legs::{DOCK_MPS, DOCK_TOLERANCE_M, EXTEND_AHEAD_M, EXTEND_BACK_M, REVERSE_MPS};
pub use crate::params::RouteParams;

/// Ports of the `route` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "route",
    summary: "the route between two nodes of a road map (GeoJSON), one leg at a time, as missions",
    inputs: &[
        Port::required("pose", MsgKind::Odometry),
        Port::required("state", MsgKind::FsmState),
        Port::optional("forks", MsgKind::Forks),
        Port::optional("orders", MsgKind::FleetOrders),
    ],
    outputs: &[
        Port::required("mission", MsgKind::Mission),
        Port::optional("forks", MsgKind::Forks),
        Port::optional("progress", MsgKind::FleetProgress),
    ],
};

const POSE: In = SPEC.input_id("pose");
const STATE: In = SPEC.input_id("state");
const FORKS: In = SPEC.input_id("forks");
const ORDERS: In = SPEC.input_id("orders");
const MISSION: Out = SPEC.output_id("mission");
const FORKS_OUT: Out = SPEC.output_id("forks");
const PROGRESS: Out = SPEC.output_id("progress");

/// Registers the operator.
pub fn register(r: &mut Registry) {
    r.register(SPEC, build);
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: RouteParams = ctx.params()?;
    let (Some(map), Some(from), Some(to)) = (
        &p.map,
        p.from.as_ref().or(p.home.as_ref()),
        p.to.as_ref().or(p.home.as_ref()),
    ) else {
        return Err(ctx.error(format!(
            "node `{}`: `params: {{ map: <file>, from: <node>, to: <node> }}` (or `home: <node>` under a fleet manager) is needed",
            ctx.id()
        )));
    };
    let full = ctx.resolve_path(map);
    let map = RoadMap::load(&full).map_err(|e| match e.0.into_iter().next() {
        Some(d) => d,
        None => ctx.error(format!(
            "node `{}`: map {} could not be read",
            ctx.id(),
            full.display()
        )),
    })?;
    for_route(map, from, to, &p)
        .map_err(|e| ctx.error(format!("node `{}`: {}: {e}", ctx.id(), full.display())))
}

/// The operator for the route from `from` to `to` on `map`, with the tunables of `p` (its
/// `map`, `from` and `to` are not used): what a `route` node runs, and what `forkflow sim` gives
/// a route scenario's `route` nodes. With `p.pick` and `p.drop` the route is a mission: to the
/// pick station, dock there (forward, slowly, to the station's pose), lift the forks, back out to
/// the node before the station, carry the bin to the drop station, dock, lower, back out, then on
/// to `to`; every step is logged with its outcome (see [`Executive::for_route`]).
pub fn for_route(
    map: RoadMap,
    from: &str,
    to: &str,
    p: &RouteParams,
) -> Result<Box<dyn Operator>, String> {
    Ok(Box::new(RouteOp::new(Executive::for_route(
        map, from, to, p,
    )?)))
}

struct RouteOp {
    exec: Executive,
    /// Driven by a fleet manager: its orders as they last came.
    orders: Option<Orders>,
}

impl RouteOp {
    /// The operator around `exec`; what building it logged goes to stderr now (building
    /// decides nothing else).
    fn new(mut exec: Executive) -> RouteOp {
        for a in exec.take_actions() {
            if let Action::Log(line) = a {
                eprintln!("route: {line}");
            }
        }
        RouteOp { exec, orders: None }
    }
}

/// Carries `actions` out in their order: messages on `out`, log lines on stderr.
fn act(actions: Vec<Action>, out: &mut Outputs) {
    for a in actions {
        match a {
            Action::Mission(m) => out.send(MISSION, *m),
            Action::Forks(f) => out.send(FORKS_OUT, f),
            Action::Progress { progress, header } => {
                if out.has(PROGRESS) {
                    out.send(PROGRESS, progress.to_msg(header));
                }
            }
            Action::Log(line) => eprintln!("route: {line}"),
        }
    }
}

impl Operator for RouteOp {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (POSE, MsgRef::Odometry(o)) => {
                let pose = Pose {
                    stamp_ns: o.header.stamp_ns,
                    position: o.pose.position(),
                    yaw: o.pose.yaw,
                    speed_mps: o.twist.v,
                };
                act(self.exec.on_pose(pose, self.orders.as_ref()), out);
            }
            (STATE, MsgRef::FsmState(s)) => {
                let report = FsmReport {
                    stamp_ns: s.header.stamp_ns,
                    mission_id: s.mission_id,
                    state: s.state,
                };
                act(self.exec.on_state(report), out);
            }
            (ORDERS, MsgRef::FleetOrders(o)) => match Orders::from_msg(self.exec.map(), o) {
                Ok(o) => {
                    self.exec.under_manager();
                    self.orders = Some(o);
                }
                Err(e) => eprintln!("route: orders refused: {e}"),
            },
            (FORKS, MsgRef::Forks(f)) => {
                let report = ForksReport {
                    lifted: f.lifted == 1,
                    loaded: f.loaded == 1,
                };
                act(self.exec.on_forks(report), out);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }
}
