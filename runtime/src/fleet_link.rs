//! The `fleet_link` operator: a forklift's link to the fleet manager over zenoh. It hands the
//! manager's latest orders to the `route` node (`orders` output) and puts the `route` node's
//! progress on the network (`progress` input), on the keys of [`orders_key`] and
//! [`progress_key`]. Like a bridge it does I/O; like every zenoh session here it scouts nothing
//! and connects only where it is told (loopback unless the dataflow says otherwise). It presents
//! its machine's certificate (mutual TLS), and the manager's router lets that certificate put
//! this robot's progress only ([`crate::security::fleet_acl`]).
//!
//! It decides nothing: a forklift that stops hearing the manager keeps the last orders it had,
//! and so stops at the end of what it was last granted.

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry};
use msgs::{MsgKind, MsgRef};
use serde::Deserialize;
use transport::LinkName;
use transport::remote::{RemoteConfig, RemotePublisher, RemoteSession, RemoteSubscriber};
use transport::tls::Tls;

/// Ports of the `fleet_link` operator.
pub const SPEC: OperatorSpec = OperatorSpec {
    name: "fleet_link",
    summary: "the forklift's link to the fleet manager over zenoh: orders in from it, progress out to it",
    inputs: &[Port::required("progress", MsgKind::FleetProgress)],
    outputs: &[Port::required("orders", MsgKind::FleetOrders)],
};

const PROGRESS: In = SPEC.input_id("progress");
const ORDERS: Out = SPEC.output_id("orders");

/// Registers `fleet_link`: its factory opens a zenoh session, so `forkflow check` runs [`check`]
/// instead.
pub fn register(r: &mut Registry) {
    r.register_io(SPEC, build, check);
}

/// The key the fleet manager puts `robot`'s orders on.
pub fn orders_key(robot: &str) -> Result<LinkName, String> {
    LinkName::new(robot, "fleet-manager", "orders").map_err(|e| e.to_string())
}

/// The key `robot`'s progress goes out on.
pub fn progress_key(robot: &str) -> Result<LinkName, String> {
    LinkName::new(robot, "fleet-link", "progress").map_err(|e| e.to_string())
}

/// The node's parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetLinkParams {
    /// The fleet manager's zenoh endpoint. Default `tls/127.0.0.1:7460` (`forkflow fleet`'s):
    /// mutual TLS with the machine's certificate, or `tcp/…` on a machine set `insecure: true`.
    #[serde(default = "default_connect")]
    pub connect: String,
}

fn default_connect() -> String {
    DEFAULT_FLEET_ENDPOINT.into()
}

/// Where `forkflow fleet` listens unless told otherwise.
pub const DEFAULT_FLEET_ENDPOINT: &str = "tls/127.0.0.1:7460";

/// The link.
pub struct FleetLink {
    _session: RemoteSession,
    orders: RemoteSubscriber,
    progress: RemotePublisher,
    /// The latest orders, their grant and limit, and ticks since they last went out: news goes
    /// out at once, the same orders again every [`RESEND_TICKS`] (for a reader that joined late).
    last: Option<(msgs::Msg, (u64, u64))>,
    since: u32,
}

/// The same orders go out again this many ticks after they last did (1 s at 20 Hz).
pub const RESEND_TICKS: u32 = 20;

/// What a link for one robot opens: its session's config and its two keys, all checked.
struct Plan {
    session: RemoteConfig,
    orders: LinkName,
    progress: LinkName,
}

impl Plan {
    /// The plan of a link for `robot` to the fleet manager at `connect`, presenting `tls` (the
    /// machine's certificate; none on a machine set `insecure: true`): refuses what
    /// [`FleetLink::open`] would refuse before opening anything (a malformed or off-host
    /// endpoint, one whose protocol is not the machine's, a robot id that makes no key), and
    /// opens nothing.
    fn new(robot: &str, connect: &str, tls: Option<Tls>) -> Result<Self, String> {
        let session = RemoteConfig {
            connect: vec![connect.to_string()],
            tls,
            ..RemoteConfig::default()
        };
        transport::remote::zenoh_config(&session).map_err(|e| e.to_string())?;
        Ok(Self {
            session,
            orders: orders_key(robot)?,
            progress: progress_key(robot)?,
        })
    }
}

impl FleetLink {
    /// A link for `robot` to the fleet manager at `connect`, presenting `tls`.
    pub fn open(robot: &str, connect: &str, tls: Option<Tls>) -> Result<Self, String> {
        let plan = Plan::new(robot, connect, tls)?;
        let session = RemoteSession::open(&plan.session).map_err(|e| e.to_string())?;
        let orders = session
            .subscriber(&plan.orders, MsgKind::FleetOrders, 4)
            .map_err(|e| e.to_string())?;
        let progress = session
            .publisher(&plan.progress, MsgKind::FleetProgress)
            .map_err(|e| e.to_string())?;
        Ok(Self {
            _session: session,
            orders,
            progress,
            last: None,
            since: 0,
        })
    }
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: FleetLinkParams = ctx.params()?;
    let tls =
        crate::security::node_tls(ctx.dataflow, ctx.node).map_err(|e| link_error(ctx, &p, e))?;
    FleetLink::open(ctx.dataflow.robot(), &p.connect, tls)
        .map(|l| Box::new(l) as Box<dyn Operator>)
        .map_err(|e| link_error(ctx, &p, e))
}

/// `fleet_link`'s parameters checked as [`FleetLink::open`] checks them, without opening the
/// session (what `forkflow check` runs).
pub fn check(ctx: &NodeContext<'_>) -> Result<(), flow::Diagnostic> {
    let p: FleetLinkParams = ctx.params()?;
    let tls = crate::security::node_tls_unmade(ctx.dataflow, ctx.node);
    Plan::new(ctx.dataflow.robot(), &p.connect, tls)
        .map(drop)
        .map_err(|e| link_error(ctx, &p, e))
}

fn link_error(ctx: &NodeContext<'_>, p: &FleetLinkParams, e: String) -> flow::Diagnostic {
    ctx.error(format!(
        "node `{}`: fleet manager at {}: {e}",
        ctx.id(),
        p.connect
    ))
}

impl Operator for FleetLink {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (PROGRESS, m @ MsgRef::FleetProgress(_)) => {
                // Nobody listening (the manager is gone) is not the forklift's failure.
                let _ = self.progress.publish(m);
            }
            (_, m) => return Err(SPEC.unexpected(input, m)),
        }
        Ok(())
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        let mut news = false;
        while let Some(m) = self.orders.try_recv() {
            if let MsgRef::FleetOrders(o) = m.as_ref() {
                let key = (o.grant, o.limit_m.to_bits());
                news |= self.last.as_ref().is_none_or(|(_, k)| *k != key);
                self.last = Some((m, key));
            }
        }
        self.since += 1;
        if let Some((m, _)) = &self.last
            && (news || self.since >= RESEND_TICKS)
        {
            self.since = 0;
            out.send(ORDERS, m.clone());
        }
        Ok(())
    }
}
