//! The process runtime: `forkflow run` starts one process per node of a machine; each runs
//! `forkflow node`, which builds its operator and links it to the others over iceoryx2 shared
//! memory ([`transport::local`]).
//!
//! - [`node::run_node`]: one node's loop — wait on every input at once, hand each message to the
//!   operator in place (a [`msgs::MsgRef`] into the shared-memory sample), publish what it sends,
//!   and tick it every `tick / speed` of wall time (sources: the bridge steps its world there).
//! - [`graph::run_graph`]: the supervisor of one machine — children in dependency order, output
//!   prefixed with their ids, failures logged and restarted by policy, the mission's report
//!   collected from the node that ends the run, everything stopped on Ctrl-C / SIGTERM or at the
//!   end, and the shared memory of dead nodes cleaned.
//!
//! Today both ends of every link must sit on the same machine; links between machines (zenoh)
//! and the monitoring taps are the next step.
#![warn(missing_docs)]

pub mod graph;
pub mod node;

/// The iceoryx2 namespace of a robot's graph: its links are `forkflow/<robot>/<node>/<output>`
/// inside it, so two robots on one machine never see each other's services.
pub fn namespace(robot: &str) -> String {
    format!("forkflow-{robot}")
}
