//! The route as a dataflow operator (`route`): the [`Executive`]'s inputs from the messages
//! (`pose`, `state`, `forks`, and a fleet manager's `orders`, checked against the map), its
//! actions out as messages (`mission`, `forks`, `progress`) and log lines on stderr. Every
//! decision is the executive's; see [`Executive`] for what it does.
//!
//! Under a fleet manager in the same process the orders and the progress go through a shared
//! [`Exchange`] instead ([`for_fleet`]); orders that come as messages are put into one too.

use flow::{NodeContext, OpError, Operator, OperatorSpec, Outputs, Port, Registry};
use msgs::{MsgKind, MsgRef};

use roadmap::RoadMap;
use roadmap::orders::{Orders, Progress};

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
    Ok(Box::new(RouteOp::new(
        Executive::for_route(map, from, to, p)?,
        None,
    )))
}

/// The operator of a forklift that a fleet manager drives through `link` (see
/// [`roadmap::orders`]), standing at node `at` of `map`; the tunables of `p` (its `map`, `from`,
/// `to`, `pick` and `drop` are not used). No corridor is ever taken as closed: a forklift
/// stopped behind another waits (see [`Executive::for_fleet`]).
pub fn for_fleet(
    map: RoadMap,
    at: usize,
    link: Link,
    p: &RouteParams,
) -> Result<Box<dyn Operator>, String> {
    Ok(Box::new(RouteOp::new(
        Executive::for_fleet(map, at, p)?,
        Some(link),
    )))
}

/// Both directions of one forklift's link to the fleet manager.
#[derive(Debug, Clone, Default)]
pub struct Exchange {
    /// Written by the fleet manager.
    pub orders: Orders,
    /// Written by the forklift.
    pub progress: Progress,
}

/// A shared [`Exchange`]: in process, the fleet manager and a forklift's `route` node hold one
/// each.
pub type Link = std::sync::Arc<std::sync::Mutex<Exchange>>;

struct RouteOp {
    exec: Executive,
    /// Driven by a fleet manager: its orders, and this forklift's progress back (shared with an
    /// in-process manager, or filled from the `orders` input).
    link: Option<Link>,
}

impl RouteOp {
    /// The operator around `exec`; what building it logged goes to stderr now (building
    /// decides nothing else).
    fn new(mut exec: Executive, link: Option<Link>) -> RouteOp {
        for a in exec.take_actions() {
            if let Action::Log(line) = a {
                eprintln!("route: {line}");
            }
        }
        RouteOp { exec, link }
    }
}

/// Carries `actions` out in their order: messages on `out`, the progress also into the
/// `exchange`, log lines on stderr.
fn act(actions: Vec<Action>, mut exchange: Option<&mut Exchange>, out: &mut Outputs) {
    for a in actions {
        match a {
            Action::Mission(m) => out.send("mission", *m),
            Action::Forks(f) => out.send("forks", f),
            Action::Progress { progress, header } => {
                let msg = progress.to_msg(header);
                if let Some(x) = exchange.as_deref_mut() {
                    x.progress = progress;
                }
                out.send("progress", msg);
            }
            Action::Log(line) => eprintln!("route: {line}"),
        }
    }
}

impl Operator for RouteOp {
    fn on_input(&mut self, input: &str, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            ("pose", MsgRef::Odometry(o)) => {
                let pose = Pose {
                    stamp_ns: o.header.stamp_ns,
                    position: o.pose.position(),
                    yaw: o.pose.yaw,
                    speed_mps: o.twist.v,
                };
                // The orders are read, and the progress written, under the exchange's lock.
                match self.link.as_ref().map(|l| l.lock()) {
                    Some(Ok(mut x)) => {
                        let actions = self.exec.on_pose(pose, Some(&x.orders));
                        act(actions, Some(&mut *x), out);
                    }
                    _ => act(self.exec.on_pose(pose, None), None, out),
                }
            }
            ("state", MsgRef::FsmState(s)) => {
                let report = FsmReport {
                    stamp_ns: s.header.stamp_ns,
                    mission_id: s.mission_id,
                    state: s.state,
                };
                act(self.exec.on_state(report), None, out);
            }
            ("orders", MsgRef::FleetOrders(o)) => match Orders::from_msg(self.exec.map(), o) {
                // Orders by message go into the same exchange an in-process manager shares.
                Ok(o) => {
                    self.exec.under_manager();
                    if let Ok(mut x) = self.link.get_or_insert_with(Default::default).lock() {
                        x.orders = o;
                    }
                }
                Err(e) => eprintln!("route: orders refused: {e}"),
            },
            ("forks", MsgRef::Forks(f)) => {
                let report = ForksReport {
                    lifted: f.lifted == 1,
                    loaded: f.loaded == 1,
                };
                act(self.exec.on_forks(report), None, out);
            }
            (_, m) => return Err(OpError::unexpected(input, m)),
        }
        Ok(())
    }
}
