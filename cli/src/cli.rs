//! Commands and their arguments.

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};
use flow::Dataflow;

use crate::exit;
use crate::graph::{self, OverrideArgs};

/// The navigation stack of an autonomous forklift, as a dataflow.
#[derive(Debug, Parser)]
#[command(name = "forkflow", version, about, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// The watching tools (monitor, topics, echo, hz, record, foxglove): the certificate
    /// directory their identity is in (`forkflow certs init`); default: the development CA.
    #[arg(long, global = true, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// The watching tools: the certificate they present to a `tls/` router (default: `monitor`,
    /// issued by the development CA when it has none).
    #[arg(long, global = true, value_name = "NAME")]
    pub identity: Option<String>,
}

/// What `forkflow certs` does.
#[derive(Debug, Subcommand)]
pub enum CertsAction {
    /// Make a site CA in DIR (made mode 0700): `ca.pem`, which every machine trusts, and
    /// `ca.key`, which issues certificates (keep it off the trucks).
    Init {
        /// The directory.
        dir: PathBuf,
    },
    /// Issue the certificate of a machine or tool: DIR/NAME.pem and DIR/NAME.key.
    Issue {
        /// The CA's directory.
        dir: PathBuf,
        /// The name (the machine's identity in the dataflow file, e.g. `forklift-1.robot`).
        name: String,
        /// What it is for: robot, offboard, monitor or fleet.
        #[arg(long)]
        role: String,
        /// An address the machine's router listens on (besides loopback), repeatable: a session
        /// dialling it checks the certificate is for it.
        #[arg(long = "ip", value_name = "ADDR")]
        ips: Vec<String>,
        /// A host name the machine is reached by, repeatable.
        #[arg(long = "host", value_name = "NAME")]
        hosts: Vec<String>,
    },
    /// List the certificates in DIR: name, role, addresses, expiry, and any that does not check
    /// out (exit 1 then).
    List {
        /// The directory.
        dir: PathBuf,
        /// One JSON line per certificate.
        #[arg(long)]
        json: bool,
    },
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a dataflow file, starting nothing; print its nodes and links (exit 0) or every
    /// error, located (exit 2). Checked: the graph (keys, links, types, cycles, machines,
    /// endpoints) and every built-in node's parameters, by building its operator as `run` and
    /// `sim` do (e.g. a safety field the scanner cannot cover, a scenario or map that does not
    /// load); a node whose build does I/O (`fleet_link`, the CAN bridge on SocketCAN, a shared
    /// simulated world) has its parameters checked without opening its session or bus. A fleet
    /// file: its own keys and the forklifts' graph, with each forklift's settings.
    Check {
        /// The dataflow file.
        #[arg(default_value = "dataflow.yml")]
        dataflow: PathBuf,
        /// Print the validated graph as JSON instead.
        #[arg(long)]
        json: bool,
        /// Also print the access control each machine's router is given (generated from the
        /// graph: who may put, hold tokens and answer on which keys).
        #[arg(long)]
        acl: bool,
    },
    /// Print a dataflow file's graph as a Mermaid flowchart.
    Graph {
        /// The dataflow file.
        #[arg(default_value = "dataflow.yml")]
        dataflow: PathBuf,
    },
    /// List the built-in operators with their typed inputs and outputs.
    Operators,
    /// Run a graph as processes, one per node of this machine, linked over shared memory, and to
    /// the graph's other machines over zenoh (this command is the machine's zenoh router); with a
    /// simulated forklift it ends when the mission ends (exit 0 success, 1 failure, 2 bad input).
    Run {
        /// The dataflow file.
        #[arg(default_value = "dataflow.yml")]
        dataflow: PathBuf,
        /// The machine whose nodes to start (default: the graph's only machine).
        #[arg(long)]
        machine: Option<String>,
        /// Run the simulated world this many times faster than real time.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// The graph's tick in ms (the simulated bridge's period).
        #[arg(long, default_value_t = 50)]
        tick_ms: u64,
        /// Print the result as one JSON line (the same as `forkflow sim --json`).
        #[arg(long)]
        json: bool,
        /// Record the run into this MCAP file from its first message: every output and every
        /// node's trace, so `forkflow replay FILE` reproduces it exactly. The nodes wait for the
        /// recorder before they start, and drop no watched message.
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        /// The file's robot id, node parameters and endpoint changed for this run.
        #[command(flatten)]
        overrides: OverrideArgs,
    },
    /// Measure: `transport` — one-way latency and throughput of the local link (iceoryx2) beside
    /// zenoh over TCP, zenoh's shared memory and the bare wake-up floor, 64 B to 4 MB, publisher
    /// and subscriber in separate processes; `monitoring` — the control loop's latency with
    /// nobody watching, with `monitor` and with `record` attached, and recorded for replay
    /// (`run --record`); `fleet` — the fleet manager
    /// at fleet scale (exit 1 if any row has a conflict or a deadlock); `sim` — the in-process
    /// simulator's real-time factor for every shipped scenario and a fixed set of generated
    /// corridors, with each node's share of the tick (exit 1 if a node failed); `loop` — each
    /// node's compute per tick in process beside the same as processes (`forkflow run`), and the
    /// loop's latency against the in-process tick; `ros2` — the loop without and with the ROS 2
    /// bridge, every topic received through a router the benchmark starts (run it from the
    /// repository: it runs `dataflow.yml` and `dataflows/ros2.yml`).
    Bench {
        /// What to measure.
        #[arg(value_enum)]
        what: BenchWhat,
        /// One JSON line per row (transport: transport, bytes, p50_us, p99_us, msgs_per_s;
        /// monitoring: mode, p50_us, p99_us, loops; fleet: nodes, robots, missions_per_hour,
        /// mean_wait_s, p99_wait_s, conflicts, deadlocks, decision_p50_ms, decision_p99_ms, …;
        /// sim: scenario, generated, success, budget, then one summary line; loop: speed, rounds,
        /// in_process_tick_p50_us, in_process_tick_p99_us, loop_p50_us, loop_p99_us, loops,
        /// runtime_ratio_p99, nodes; ros2: bridge, p50_us, p99_us, loops, then topic, messages,
        /// bytes, per_loop, then p99_ratio, goal_ratio, met).
        #[arg(long)]
        json: bool,
        /// monitoring, sim, loop: the graph to run (one machine).
        #[arg(long, default_value = "dataflow.yml")]
        dataflow: PathBuf,
        /// sim: the folder of shipped scenarios (`*.yml`).
        #[arg(long, default_value = "sim/scenarios")]
        scenarios: PathBuf,
        /// sim: how many generated corridors to add (cases 0.. of the family of `--seed`).
        #[arg(long, default_value_t = 10)]
        generated: usize,
        /// sim: the generated corridors' family.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// monitoring, loop, ros2: the pace of its runs.
        #[arg(long, default_value_t = 5.0)]
        speed: f64,
        /// monitoring, loop, ros2: runs of each mode, in turn (the figures are their medians).
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// fleet: one small case (1k nodes, 10 robots, 1 simulated hour) instead of the table.
        #[arg(long)]
        quick: bool,
    },
    /// Show running robots: their machines, nodes (alive or lost, with their health), FSM state,
    /// pose and control-loop latency. Read-only: it subscribes, never publishes into a graph.
    Monitor {
        /// The zenoh router to connect to (a `forkflow run` supervisor, here or on another machine).
        #[arg(long, default_value = runtime::watch::DEFAULT_CONNECT)]
        connect: String,
        /// Only this robot (default: every robot reachable).
        #[arg(long)]
        robot: Option<String>,
        /// Print one snapshot and exit.
        #[arg(long)]
        once: bool,
        /// With --once: the snapshot as one JSON line.
        #[arg(long)]
        json: bool,
    },
    /// List the live topics (every node output being published) with their types and rates.
    Topics {
        /// The zenoh router to connect to.
        #[arg(long, default_value = runtime::watch::DEFAULT_CONNECT)]
        connect: String,
        /// How long to listen, s.
        #[arg(long = "for", default_value_t = 2.0)]
        for_s: f64,
        /// One JSON line per topic: key, type, hz, count, bytes.
        #[arg(long)]
        json: bool,
    },
    /// Print the messages on a key (e.g. `forkflow/forklift-1/fsm/state`) as JSON lines.
    Echo {
        /// The key (zenoh key expression; `*` and `**` allowed).
        key: String,
        /// The zenoh router to connect to.
        #[arg(long, default_value = runtime::watch::DEFAULT_CONNECT)]
        connect: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<usize>,
        /// Stop after this long, s (default: until Ctrl-C).
        #[arg(long = "for")]
        for_s: Option<f64>,
    },
    /// Print the rate of the messages on a key once a second.
    Hz {
        /// The key (zenoh key expression).
        key: String,
        /// The zenoh router to connect to.
        #[arg(long, default_value = runtime::watch::DEFAULT_CONNECT)]
        connect: String,
        /// Stop after this long, s (default: until Ctrl-C).
        #[arg(long = "for")]
        for_s: Option<f64>,
    },
    /// Run one process of a graph: one node, or the nodes that share a process (what `forkflow
    /// run` starts for each process of built-in operators).
    Node {
        /// The nodes' ids (several: they share this process and its one thread).
        #[arg(required = true, value_name = "ID")]
        ids: Vec<String>,
        /// The dataflow file.
        #[arg(long, default_value = "dataflow.yml")]
        dataflow: PathBuf,
        /// Time runs this many times faster than real time.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// The graph's tick in ms.
        #[arg(long, default_value_t = 50)]
        tick_ms: u64,
        /// The file's robot id, node parameters and endpoint changed for this run.
        #[command(flatten)]
        overrides: OverrideArgs,
    },
    /// Run scenarios through the whole graph in process, in lockstep with the simulator, and
    /// print the paper's metrics (exit 0 when every scenario went as expected, 1 otherwise).
    #[command(group = clap::ArgGroup::new("seeded").args(["map", "random"]))]
    Sim {
        /// Scenario files (sim/scenarios/*.yml).
        #[arg(required_unless_present_any = ["map", "random"], conflicts_with = "map")]
        scenarios: Vec<PathBuf>,
        /// Generate and run this many corridors of a seeded family (`--seed`): straight, bending
        /// and L-shaped, loaded or not, boxes leaving gaps from `--min-gap`, some moving, one in
        /// ten closed (expected to stop safely); a summary by narrowest gap instead of the table.
        #[arg(long, conflicts_with = "map", value_name = "N")]
        random: Option<usize>,
        /// With --random: the narrowest gap a feasible case leaves beside a box, m (from 1.2,
        /// the unloaded truck with 0.20 m a side, the default; loaded cases at least 1.3).
        #[arg(long = "min-gap", requires = "random", allow_negative_numbers = true)]
        min_gap: Option<f64>,
        /// With --random: write the generated scenario files into this folder first, to rerun a
        /// case by name.
        #[arg(long, requires = "random", value_name = "DIR")]
        save: Option<PathBuf>,
        /// Scenarios run at once (default: the computer's cores); the results are the same as
        /// one at a time, printed in the same order.
        #[arg(long, conflicts_with = "map")]
        jobs: Option<usize>,
        /// The graph to run (default: dataflow.yml; with --map: dataflows/fleet_robot.yml, whose
        /// `route` node the fleet manager drives through its `fleet_link` node).
        #[arg(long)]
        dataflow: Option<PathBuf>,
        /// Instead of scenarios: a fleet of forklifts sharing this road map (GeoJSON), each its
        /// own whole stack in one simulated world, under the fleet manager.
        #[arg(long)]
        map: Option<PathBuf>,
        /// With --map: how many forklifts (each starts at a parking place of its own).
        #[arg(long, default_value_t = 3, requires = "map")]
        fleet: usize,
        /// With --map: missions per forklift (pick a bin, set it down, back home).
        #[arg(long, default_value_t = 1, requires = "map")]
        missions: usize,
        /// With --map: chooses the missions' stations; with --random: the family of corridors.
        #[arg(long, default_value_t = 7, requires = "seeded")]
        seed: u64,
        /// With --map: the sim time limit, s.
        #[arg(long = "time-limit", default_value_t = 1800.0, requires = "map")]
        time_limit_s: f64,
        /// One JSON object per scenario, one line each, instead of the table.
        #[arg(long)]
        json: bool,
        /// Write a picture of the run (with several scenarios: one file each, named after them).
        #[arg(long)]
        svg: Option<PathBuf>,
        /// Write a trace of the run as CSV (with several scenarios: one file each).
        #[arg(long, conflicts_with = "map")]
        csv: Option<PathBuf>,
        /// Record every message of the run as MCAP (with several scenarios: one file each);
        /// `forkflow replay` plays it back.
        #[arg(long, conflicts_with = "map")]
        record: Option<PathBuf>,
        /// Instead of running: write the scenario's world as a Nav2 map (this YAML and a PGM
        /// beside it, 0.05 m cells: its walls and static boxes, not the moving ones), the site
        /// map of the `localization` node.
        #[arg(long = "export-map", value_name = "FILE.yaml", conflicts_with_all = ["map", "random"])]
        export_map: Option<PathBuf>,
    },
    /// The site's certificates for mutual TLS on every zenoh link: make a CA, issue a machine's
    /// or a tool's certificate, list what a directory holds.
    Certs {
        /// What to do.
        #[command(subcommand)]
        action: CertsAction,
    },
    /// The fleet manager for forklifts on a road map: listens for their `fleet_link` nodes,
    /// gives each its missions (home → pick → drop → home) and its orders, until every mission
    /// is done (exit 0), Ctrl-C or --for (exit 1).
    Fleet {
        /// The road map (GeoJSON).
        #[arg(long)]
        map: PathBuf,
        /// The forklifts' robot ids, comma separated; each starts at the map's parking places in
        /// order.
        #[arg(long, value_delimiter = ',', required = true)]
        robots: Vec<String>,
        /// Missions per forklift.
        #[arg(long, default_value_t = 1)]
        missions: usize,
        /// Chooses the missions' stations.
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Where to listen (loopback unless a deployment says otherwise): `tls/…`, mutual TLS
        /// under access control from the fleet; `tcp/…` only with --insecure.
        #[arg(long, default_value = runtime::fleet_link::DEFAULT_FLEET_ENDPOINT)]
        listen: String,
        /// The directory of the site's certificates (`forkflow certs init`); without it, the
        /// development CA's (made on first use, said so).
        #[arg(long)]
        certs: Option<PathBuf>,
        /// The manager's certificate in --certs (default `fleet-manager`).
        #[arg(long)]
        identity: Option<String>,
        /// Plain TCP (`--listen tcp/…`): anyone who reaches the router can give orders.
        #[arg(long)]
        insecure: bool,
        /// Give up after this long, s of the fleet's time.
        #[arg(long = "for")]
        for_s: Option<f64>,
        /// The pace the forklifts' graphs were asked for (their `forkflow run --speed`): the
        /// manager's clock is theirs (their progress's stamps); this paces only the give-up of
        /// `--for` while they do not report.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
    },
    /// Record every output of a running graph (from its zenoh taps) into an MCAP file, until
    /// Ctrl-C, --for, or the end of the run.
    Record {
        /// The MCAP file to write.
        out: PathBuf,
        /// The zenoh router to connect to.
        #[arg(long, default_value = runtime::watch::DEFAULT_CONNECT)]
        connect: String,
        /// Only this robot.
        #[arg(long)]
        robot: Option<String>,
        /// Only these outputs, `node/output`, comma separated (default: all).
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// Stop after this long, s.
        #[arg(long = "for")]
        for_s: Option<f64>,
    },
    /// Serve the running graph to the Foxglove app: a Foxglove WebSocket server fed from the
    /// zenoh taps (scan, costmap, paths, pose, FSM state, …), on loopback unless --host.
    Foxglove {
        /// The zenoh router to connect to.
        #[arg(long, default_value = runtime::watch::DEFAULT_CONNECT)]
        connect: String,
        /// The address to listen on.
        #[arg(long, default_value = "127.0.0.1")]
        host: String,
        /// The port to listen on (0: a free one, printed).
        #[arg(long, default_value_t = 8765)]
        port: u16,
        /// Only this robot.
        #[arg(long)]
        robot: Option<String>,
    },
    /// The shortest route on a road map (GeoJSON, Nav2 route-graph layout) between two nodes,
    /// by id or name, with its legs (exit 0; 1 when there is no route; 2 for a bad map or node).
    Route {
        /// The map (maps/factory.geojson).
        map: PathBuf,
        /// The start node: its name or id.
        #[arg(long)]
        from: String,
        /// The goal node: its name or id.
        #[arg(long)]
        to: String,
        /// Edges to keep off (closed corridors), by feature id, comma separated.
        #[arg(long, value_delimiter = ',')]
        avoid: Vec<u64>,
        /// The route as one JSON line: from, to, found, nodes, edges, length_m, drive_s, cost_s,
        /// legs.
        #[arg(long)]
        json: bool,
        /// Also write the route as GeoJSON (a LineString and its nodes), for a viewer.
        #[arg(long)]
        geojson: Option<PathBuf>,
    },
    /// Play a recording back into the in-process stack in place of its bridge and check that the
    /// stack produces the recorded commands again, bit for bit (exit 0 if it does, 1 if not).
    Replay {
        /// The MCAP recording.
        recording: PathBuf,
        /// The graph to replay into (default: the one a `forkflow run --record` recording was
        /// made with, as it was then; else `dataflow.yml`).
        #[arg(long)]
        dataflow: Option<PathBuf>,
        /// The node the recording stands in for.
        #[arg(long, default_value = "bridge")]
        bridge: String,
        /// The robot, if the recording holds several.
        #[arg(long)]
        robot: Option<String>,
        /// Build the graph's active operators too (a second bridge, `fleet_link`, a shared world:
        /// whatever opens a session, a socket or a bus); refused by default, warned about.
        #[arg(long)]
        allow_active: bool,
        /// The result as one JSON line.
        #[arg(long)]
        json: bool,
    },
}

/// What `forkflow bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchWhat {
    /// The links: iceoryx2, zenoh TCP, zenoh shared memory, and the wake-up floor.
    Transport,
    /// What watching costs the control loop: the graph run with nobody watching, with
    /// `monitor` attached and with `record` attached, side by side.
    Monitoring,
    /// The fleet manager at scale: a graph-level simulation of 10–100 forklifts on generated
    /// 1k- and 10k-node factory maps for 8 simulated hours, with reservations and with
    /// collisions ignored.
    Fleet,
    /// The simulator in process: the real-time factor of each shipped scenario and of a fixed
    /// set of generated corridors, and each node's share of the tick.
    Sim,
    /// Where the loop's time goes: each node's compute per tick in process and as processes, and
    /// the loop's latency against the in-process tick.
    Loop,
    /// What the ROS 2 bridge costs the loop: the default graph without and with it
    /// (`dataflows/ros2.yml`), publishing to a router the benchmark starts and reads through.
    Ros2,
}

/// Runs a command; returns the process exit code.
pub fn run(cli: Cli) -> u8 {
    crate::set_tool_identity(cli.certs.clone(), cli.identity.clone());
    match cli.command {
        Command::Certs { action } => crate::certs::run(action),
        Command::Check {
            dataflow,
            json,
            acl,
        } => check(&dataflow, json, acl),
        Command::Graph { dataflow } if stack::fleet_file::is_fleet_file(&dataflow) => {
            match stack::fleet_file::mermaid(&dataflow) {
                Ok(m) => {
                    print!("{m}");
                    exit::OK
                }
                Err(e) => exit::report(&e),
            }
        }
        Command::Graph { dataflow } => match graph::load(&dataflow) {
            Ok(df) => {
                print!("{}", df.to_mermaid());
                exit::OK
            }
            Err(code) => code,
        },
        Command::Operators => {
            print!("{}", operators());
            exit::OK
        }
        Command::Run {
            dataflow,
            machine,
            speed,
            tick_ms,
            json,
            record,
            overrides,
        } => crate::run::run(
            &dataflow,
            machine.as_deref(),
            speed,
            tick_ms,
            json,
            record.as_deref(),
            &overrides,
        ),
        Command::Bench {
            what: BenchWhat::Transport,
            json,
            ..
        } => stack::bench::transport::run_cli(json),
        Command::Bench {
            what: BenchWhat::Monitoring,
            json,
            dataflow,
            speed,
            rounds,
            ..
        } => crate::bench_monitoring::run(&dataflow, speed, rounds, json),
        Command::Bench {
            what: BenchWhat::Ros2,
            json,
            speed,
            rounds,
            ..
        } => crate::bench_ros2::run(speed, rounds, json),
        Command::Bench {
            what: BenchWhat::Fleet,
            json,
            quick,
            ..
        } => crate::bench_fleet::run(json, quick),
        Command::Bench {
            what: BenchWhat::Sim,
            json,
            dataflow,
            scenarios,
            generated,
            seed,
            ..
        } => crate::bench_sim::run(&dataflow, &scenarios, generated, seed, json),
        Command::Bench {
            what: BenchWhat::Loop,
            json,
            dataflow,
            speed,
            rounds,
            ..
        } => crate::bench_loop::run(&dataflow, speed, rounds, json),
        Command::Node {
            ids,
            dataflow,
            speed,
            tick_ms,
            overrides,
        } => crate::run::node(&ids, &dataflow, speed, tick_ms, &overrides),
        Command::Monitor {
            connect,
            robot,
            once,
            json,
        } => crate::watch::monitor(&connect, robot.as_deref(), once, json),
        Command::Topics {
            connect,
            for_s,
            json,
        } => crate::watch::topics(&connect, for_s, json),
        Command::Echo {
            key,
            connect,
            count,
            for_s,
        } => crate::watch::echo(&connect, &key, count, for_s),
        Command::Route {
            map,
            from,
            to,
            avoid,
            json,
            geojson,
        } => crate::route::run(&map, &from, &to, &avoid, json, geojson.as_deref()),
        Command::Hz {
            key,
            connect,
            for_s,
        } => crate::watch::hz(&connect, &key, for_s),
        Command::Sim {
            map: Some(map),
            dataflow,
            fleet,
            missions,
            seed,
            time_limit_s,
            json,
            svg,
            ..
        } => crate::sim::fleet(
            &dataflow.unwrap_or_else(|| PathBuf::from("dataflows/fleet_robot.yml")),
            &stack::FleetSim {
                map,
                forklifts: fleet,
                missions,
                seed,
                time_limit_s,
                lose_manager_at_s: None,
            },
            json,
            svg.as_deref(),
        ),
        Command::Sim {
            scenarios,
            export_map: Some(yaml),
            ..
        } => crate::sim::export_map(&scenarios, &yaml),
        Command::Sim {
            scenarios,
            random,
            min_gap,
            save,
            jobs,
            seed,
            dataflow,
            json,
            svg,
            csv,
            record,
            ..
        } => {
            let min_gap = min_gap.unwrap_or(sim::generate::FEASIBLE_GAP_M);
            let random = match random.map(|n| (n, sim::generate::Family::new(seed, min_gap))) {
                None => None,
                Some((0, _)) => {
                    eprintln!(
                        "error: --random must be at least 1 (how many corridors to generate)"
                    );
                    return crate::exit::BAD_INPUT;
                }
                Some((n, Ok(f))) => Some((n, f)),
                Some((_, Err(e))) => {
                    eprintln!("error: {e}");
                    return crate::exit::BAD_INPUT;
                }
            };
            crate::sim::run(&crate::sim::SimArgs {
                scenarios,
                random,
                save,
                jobs: jobs.unwrap_or_else(|| {
                    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
                }),
                dataflow: dataflow.unwrap_or_else(|| PathBuf::from("dataflow.yml")),
                json,
                svg,
                csv,
                record,
            })
        }
        Command::Fleet {
            map,
            robots,
            missions,
            seed,
            listen,
            certs,
            identity,
            insecure,
            for_s,
            speed,
        } => crate::fleet::run(&stack::fleet_manager::FleetArgs {
            map,
            robots,
            missions,
            seed,
            listen,
            certs,
            identity,
            insecure,
            graph: None,
            for_s,
            speed,
        }),
        Command::Record {
            out,
            connect,
            robot,
            topics,
            for_s,
        } => crate::record::record(&out, &connect, robot.as_deref(), &topics, for_s),
        Command::Foxglove {
            connect,
            host,
            port,
            robot,
        } => crate::foxglove::run(&connect, &host, port, robot.as_deref()),
        Command::Replay {
            recording,
            dataflow,
            bridge,
            robot,
            allow_active,
            json,
        } => crate::record::replay(
            &recording,
            dataflow.as_deref(),
            &bridge,
            robot.as_deref(),
            allow_active,
            json,
        ),
    }
}

fn check(path: &Path, json: bool, acl: bool) -> u8 {
    if stack::fleet_file::is_fleet_file(path) {
        return crate::fleet_file::check(path);
    }
    let df = match graph::load(path) {
        Ok(df) => df,
        Err(code) => return code,
    };
    if let Err(e) = crate::registry().check_operators(&df) {
        return exit::report(&e);
    }
    let certs = runtime::security::check_certificates(&df);
    if !certs.is_empty() {
        for e in &certs {
            eprintln!("{}: {e}", path.display());
        }
        eprintln!(
            "error: {} certificate problem(s); nothing was started",
            certs.len()
        );
        return exit::BAD_INPUT;
    }
    if json {
        let mut v = graph_json(&df);
        if acl {
            v["acl"] = (0..df.machines().len())
                .map(|m| {
                    let m = flow::MachineIndex(m);
                    let name = df.machines()[m.0].name.clone();
                    let acl = runtime::security::machine_acl(&df, m).map(|a| a.to_zenoh());
                    serde_json::json!({ "machine": name, "access_control": acl })
                })
                .collect();
        }
        println!("{v}");
    } else {
        print!("{}", df.summary());
        if acl {
            // One set of rules from the whole graph, given to each TLS machine's router.
            let mut printed = false;
            for (i, machine) in df.machines().iter().enumerate() {
                match runtime::security::machine_acl(&df, flow::MachineIndex(i)) {
                    Some(a) if !printed => {
                        println!("access control of every machine's router (mutual TLS):");
                        print!("{}", a.describe());
                        printed = true;
                    }
                    Some(_) => {}
                    None => println!(
                        "machine `{}` is `insecure: true`: plain TCP, no access control",
                        machine.name
                    ),
                }
            }
        }
        println!("ok: {} is a valid graph", path.display());
    }
    exit::OK
}

/// The validated graph as JSON: robot, machines, nodes (with outputs and the process each runs
/// in) and links.
pub fn graph_json(df: &Dataflow) -> serde_json::Value {
    let nodes: Vec<serde_json::Value> = df
        .order()
        .iter()
        .map(|&i| {
            let n = df.node(i);
            let process = df.process_of(i).name;
            let (kind, what) = match &n.kind {
                flow::NodeKind::Operator(o) => ("operator", o.clone()),
                flow::NodeKind::Executable { path, .. } => ("executable", path.clone()),
            };
            serde_json::json!({
                "id": n.id(),
                kind: what,
                "machine": df.machines()[n.machine.0].name,
                "process": process,
                "outputs": n.outputs.iter().map(|o| serde_json::json!({"name": o.name, "type": o.kind.name()})).collect::<Vec<_>>(),
            })
        })
        .collect();
    let links: Vec<serde_json::Value> = df
        .links()
        .map(|(to, inp)| {
            let from = df.node(inp.from);
            serde_json::json!({
                "from": format!("{}/{}", from.id(), from.outputs[inp.output].name),
                "to": format!("{}/{}", df.node(to).id(), inp.name),
                "type": inp.kind.name(),
                "delay": inp.delay,
            })
        })
        .collect();
    serde_json::json!({
        "robot": df.robot(),
        "machines": df.machines().iter().map(|m| serde_json::json!({"name": m.name, "listen": m.listen, "connect": m.connect})).collect::<Vec<_>>(),
        "nodes": nodes,
        "links": links,
    })
}

/// The built-in operators with their ports, one block each.
pub fn operators() -> String {
    let r = crate::registry();
    let mut s = String::new();
    for spec in r.specs() {
        s += &format!("{}\n  {}\n", spec.name, spec.summary);
        for (dir, ports) in [("in ", spec.inputs), ("out", spec.outputs)] {
            for p in ports {
                let opt = if p.required { "" } else { " (optional)" };
                s += &format!("  {dir} {:<10} {}{opt}\n", p.name, p.kind);
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_read_back_from_their_arguments() {
        let o = flow::Overrides {
            robot: Some("forklift-2".into()),
            sets: vec![
                ("bridge".into(), "home".into(), serde_json::json!("p2")),
                (
                    "planner".into(),
                    "smoothing_window_m".into(),
                    serde_json::json!(2.5),
                ),
            ],
            listen: vec!["tls/127.0.0.1:0".into()],
            connect: vec!["tls/127.0.0.1:7460".into()],
            processes: vec![
                ("*".into(), "stack".into()),
                ("bridge".into(), "sim".into()),
            ],
        };
        assert_eq!(OverrideArgs::from_args(&o.to_args()), Ok(o));
        assert!(OverrideArgs::from_args(&["--process".into(), "planner".into()]).is_err());
        assert!(OverrideArgs::from_args(&["--process".into(), "a=b c".into()]).is_err());
        assert_eq!(OverrideArgs::from_args(&[]), Ok(flow::Overrides::default()));
        assert!(OverrideArgs::from_args(&["--speed".into(), "5".into()]).is_err());
        assert!(OverrideArgs::from_args(&["--set".into(), "no-equals".into()]).is_err());
    }
}
