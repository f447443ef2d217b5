//! The process runtime: `forkflow run` starts one process per node of a machine; each runs
//! `forkflow node`, which builds its operator and links it to the others: over iceoryx2 shared
//! memory ([`transport::local`]) on its own machine, over zenoh ([`transport::remote`]) to the
//! other machines of the graph.
//!
//! - [`node::run_node`]: one node's loop — wait on every input at once, hand each message to the
//!   operator (in place, a [`msgs::MsgRef`] into the shared-memory sample, for a local input),
//!   publish what it sends, and tick it every `tick / speed` of wall time (sources: the bridge
//!   steps its world there; above real time it may hold its tick for the stack's answer,
//!   [`pace`]). Every output is also a zenoh *tap*: encoded and put on
//!   `forkflow/<robot>/<node>/<output>` only while a remote subscriber matches — which is also how
//!   an input on another machine is fed. Each node holds a liveliness token and puts a
//!   [`msgs::Health`] once a second on `forkflow/<robot>/@health/<node>`.
//! - [`graph::run_graph`]: the supervisor of one machine — a zenoh router on the machine's
//!   endpoints (its nodes are its clients; it connects to the other machines' routers), children
//!   in dependency order, output prefixed with their ids, failures logged and restarted by policy,
//!   other machines reported as they join and leave, the mission's report collected from the node
//!   that ends the run (and shared with the other machines), everything stopped on Ctrl-C /
//!   SIGTERM or at the end, and the shared memory of dead nodes cleaned.
#![warn(missing_docs)]

pub mod fleet_link;
pub mod foxglove_views;
pub mod graph;
pub mod latency;
pub mod node;
pub mod pace;
pub mod recording;
pub mod security;
pub mod watch;

/// The iceoryx2 namespace of one machine's part of a robot's graph: its links are
/// `forkflow/<robot>/<node>/<output>` inside it, so two robots (or two machines sharing one
/// `/dev/shm`, as network namespaces do) never see each other's services.
pub fn namespace(robot: &str, machine: &str) -> String {
    format!("forkflow-{robot}-{machine}")
}

/// Where a node reaches its machine's router: the machine's first loopback listen endpoint, or
/// else its first one.
pub fn router_endpoint(machine: &flow::Machine) -> Option<String> {
    machine
        .listen
        .iter()
        .find(|e| e.starts_with("tls/127.") || e.starts_with("tcp/127."))
        .or_else(|| machine.listen.first())
        .cloned()
}

/// The liveliness token and health key of a node.
pub fn health_key(robot: &str, node: &str) -> String {
    format!("forkflow/{robot}/@health/{node}")
}

/// The key a simulated forklift's footprint goes out on, in a world shared by forklifts that run
/// as separate graphs (`sim_bridge`'s `shared_world`): its own verbatim key space, which no
/// dataflow link, tap or `forkflow topics` ever matches.
pub fn world_key(robot: &str) -> String {
    format!("forkflow/@world/{robot}")
}

/// The liveliness token of a machine's supervisor.
pub fn machine_key(robot: &str, machine: &str) -> String {
    format!("forkflow/{robot}/@machine/{machine}")
}

/// Where the machine that ends the run puts its report for the others.
pub fn report_key(robot: &str) -> String {
    format!("forkflow/{robot}/@report")
}

/// Makes the calling thread a background one: it runs only when no thread of normal priority
/// wants the CPU and gives way to one at once when it wakes (`SCHED_IDLE`; niceness 10 where that
/// is refused). The threads that watch, trace or record a graph run so; its control loop never
/// waits for them to be scheduled.
pub fn background_thread() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler and setpriority have no memory effects; pid 0 / the thread id
    // change the scheduling of the calling thread only.
    unsafe {
        if libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) != 0 {
            let tid = libc::gettid() as libc::id_t;
            let _ = libc::setpriority(libc::PRIO_PROCESS, tid, 10);
        }
    }
}
