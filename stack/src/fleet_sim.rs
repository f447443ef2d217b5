//! Several forklifts in one simulated world, each driven by its own whole stack, sharing the
//! corridors of a road map under one fleet manager: what `forkflow sim --map … --fleet N` runs.
//!
//! Each forklift is its own in-process graph (the dataflow's nodes, `dataflows/fleet_robot.yml`
//! by default: its `sim_bridge` on a world of the whole map, its `route` node driven by the fleet
//! manager), all stepped in lockstep, tick by tick. Every bridge posts its footprint on a shared
//! board after its step and sees the others' before the next: each forklift's lidar sees the
//! others, and touching one is a collision. The fleet manager ([`fleet::FleetManager`]) grants
//! each forklift a timetable for its mission (home → pick station → drop station → home);
//! [`fleet::Exec`] carries the timetables out in their order, telling each forklift how far it may
//! drive now.
//!
//! The orders and the progress travel as messages, on the same links as between processes: the
//! graph's `fleet_link` node is taken over by an in-process link ([`ManagerLink`]) that hands the
//! manager's orders to the `route` node on `orders` and the `route` node's `progress` to the
//! manager. The `route` node is built from the graph, as in a process, with its `home` (the
//! forklift's parking place) and `map` set; it never knows which executor runs it.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use flow::{
    Dataflow, Diagnostics, In, InProcess, NodeIndex, OpError, Operator, Out, Outputs, Overrides,
    Registry,
};
use msgs::{Frame, Header, MsgRef};
use roadmap::RoadMap;
use roadmap::orders::Progress;
use runtime::fleet_link::SPEC as LINK;
use sim::{Report, Scenario, World};

use sim_bridge::{Board, BridgeParams, SimBridge, WorldSlot, parked_scenario};

/// No forklift has moved for this long while some had work: the run stops, s of sim time.
pub const STALL_S: f64 = 120.0;

/// What to simulate.
#[derive(Debug, Clone)]
pub struct FleetSim {
    /// The road map.
    pub map: std::path::PathBuf,
    /// How many forklifts (each starts at a parking place of its own).
    pub forklifts: usize,
    /// Missions for each forklift: pick a bin at a pick station, set it down at a drop station,
    /// back home.
    pub missions: usize,
    /// Chooses the stations.
    pub seed: u64,
    /// Sim time limit, s.
    pub time_limit_s: f64,
    /// From this sim time on the fleet manager is gone: no more orders, nobody listening (a
    /// test of what the forklifts do then: each stops where its last orders let it).
    pub lose_manager_at_s: Option<f64>,
}

/// How one forklift of the fleet did.
#[derive(Debug)]
pub struct ForkliftRun {
    /// Its id (`forklift-1`, …).
    pub robot: String,
    /// The simulator's judgement of its run (its `success`: every mission done, nothing touched,
    /// never out of the corridors).
    pub report: Report,
    /// Missions given.
    pub missions: usize,
    /// Missions done (home again with the bin delivered).
    pub missions_done: usize,
    /// Its scenario (for the picture).
    pub scenario: Scenario,
    /// Its world at the end.
    pub world: Option<World>,
    /// Its last grant's path length, m (0 without a grant).
    pub path_m: f64,
    /// How far along that path the fleet manager last let it drive, m.
    pub granted_m: f64,
    /// How far along it the forklift says it came, m (its last progress).
    pub along_m: f64,
    /// Where and how long it stood at the end of what it was granted (waits of a second or
    /// more), in order.
    pub waits: Vec<fleet::Wait>,
}

/// How the fleet did.
#[derive(Debug)]
pub struct FleetRun {
    /// One per forklift.
    pub forklifts: Vec<ForkliftRun>,
    /// Sim time run, s.
    pub sim_time_s: f64,
    /// Set when the run was cut short (a node failed, the fleet stalled), in words.
    pub error: Option<String>,
    /// The closest any two forklifts' footprints came, m (ground truth, every tick; 0: touched).
    pub min_gap_m: f64,
}

fn node_of(df: &Dataflow, op: &str) -> Result<NodeIndex, Diagnostics> {
    let found: Vec<NodeIndex> = df
        .order()
        .iter()
        .copied()
        .filter(|&i| df.node(i).operator() == Some(op))
        .collect();
    match found[..] {
        [one] => Ok(one),
        _ => Err(df
            .source()
            .error(format!(
                "a fleet simulation needs exactly one `{op}` node in the graph, it has {}",
                found.len()
            ))
            .into()),
    }
}

/// Both directions of one forklift's link to the in-process fleet manager, as messages.
#[derive(Debug, Default)]
struct Mailbox {
    /// The manager's orders as they stand (none before its first grant).
    orders: Option<Box<msgs::FleetOrders>>,
    /// The forklift's last progress.
    progress: Option<Progress>,
}

/// In place of a forklift's `fleet_link` node (its ports): each tick the manager's orders out on
/// `orders`, as the manager puts them every period; what comes on `progress` back to it.
pub struct ManagerLink {
    mailbox: Arc<Mutex<Mailbox>>,
}

const LINK_PROGRESS: In = LINK.input_id("progress");
const LINK_ORDERS: Out = LINK.output_id("orders");

impl Operator for ManagerLink {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (LINK_PROGRESS, MsgRef::FleetProgress(p)) => {
                if let Ok(mut m) = self.mailbox.lock() {
                    m.progress = Some(Progress::from_msg(p));
                }
            }
            (_, m) => return Err(LINK.unexpected(input, m)),
        }
        Ok(())
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if let Some(o) = self.mailbox.lock().ok().and_then(|m| m.orders.clone()) {
            out.send(LINK_ORDERS, o);
        }
        Ok(())
    }
}

struct Forklift {
    id: String,
    ex: InProcess,
    mailbox: Arc<Mutex<Mailbox>>,
    slot: WorldSlot,
    scenario: Scenario,
}

/// Runs the fleet: every forklift through the graph `df` (its `sim_bridge` and `fleet_link` nodes
/// taken over, its `route` node given the forklift's `home` and the map, every node but those
/// two built from `registry`).
pub fn run_fleet(
    df: &Dataflow,
    registry: &Registry,
    cfg: &FleetSim,
) -> Result<FleetRun, Diagnostics> {
    let bridge = node_of(df, "sim_bridge")?;
    let route_node = node_of(df, "route")?;
    let link_node = node_of(df, LINK.name)?;
    let bp: BridgeParams = df.params(bridge)?;
    let map = RoadMap::load(&cfg.map)?;
    let homes = map.parking_places();
    let whole = |msg: String| -> Diagnostics {
        config::Source::new(cfg.map.display().to_string(), "")
            .error(msg)
            .into()
    };
    if cfg.forklifts == 0 || homes.len() < cfg.forklifts {
        return Err(whole(format!(
            "{} forklifts asked, the map has {} parking places (dead-end holding points or chargers): {}",
            cfg.forklifts,
            homes.len(),
            homes
                .iter()
                .map(|&n| map.nodes[n].label())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let missions = fleet::dispatch::random_missions(&map, cfg.forklifts, cfg.missions, cfg.seed)
        .map_err(&whole)?;
    let board: Board = Arc::new(Mutex::new(vec![None; cfg.forklifts]));
    let mut forklifts = Vec::with_capacity(cfg.forklifts);
    for (k, &home) in homes.iter().take(cfg.forklifts).enumerate() {
        let id = format!("forklift-{}", k + 1);
        let scenario = parked_scenario(&cfg.map, &map, home, &id, k, cfg.time_limit_s + 60.0)?;
        let mailbox = Arc::new(Mutex::new(Mailbox::default()));
        let slot: WorldSlot = Arc::new(Mutex::new(None));
        // The route node as the fleet file sets it for a process: at home, on this map.
        let map_file = std::path::absolute(&cfg.map).unwrap_or_else(|_| cfg.map.clone());
        let mut graph = df.clone();
        let route_id = graph.node(route_node).id().to_string();
        graph
            .apply(&Overrides {
                sets: vec![
                    (
                        route_id.clone(),
                        "home".into(),
                        map.nodes[home].label().into(),
                    ),
                    (
                        route_id,
                        "map".into(),
                        map_file.display().to_string().into(),
                    ),
                ],
                ..Overrides::default()
            })
            .map_err(|e| df.error_at_node(route_node, format!("{id}: {e}")))?;
        let overrides: Vec<(String, Box<dyn Operator>)> = vec![
            (
                df.node(bridge).id().to_string(),
                Box::new(
                    SimBridge::new(&scenario, bp.period_ms, bp.watchdog_ms)
                        .with_slot(slot.clone())
                        .in_fleet(board.clone(), k),
                ),
            ),
            (
                df.node(link_node).id().to_string(),
                Box::new(ManagerLink {
                    mailbox: mailbox.clone(),
                }),
            ),
        ];
        let ex = InProcess::with_overrides(&graph, registry, overrides)?;
        forklifts.push(Forklift {
            id,
            ex,
            mailbox,
            slot,
            scenario,
        });
    }
    let safety = fleet::Safety::stack();
    let ids: Vec<String> = forklifts.iter().map(|f| f.id.clone()).collect();
    let mut fleet = fleet::Dispatcher::new(&map, safety, &ids, &homes[..cfg.forklifts], missions)
        .map_err(|e| whole(format!("fleet: {e}")))?;
    let period_s = bp.period_ms as f64 * 1e-3;
    let max_ticks = (cfg.time_limit_s / period_s).ceil() as u64;
    let mut observer = |_: u64, _: &str, _: &str, _: &msgs::Msg| {};
    let mut error = None;
    let mut min_gap_m = f64::INFINITY;
    let mut tick = 0u64;
    let started = Instant::now();
    'run: while tick < max_ticks {
        let now = tick as f64 * period_s;
        let manager_up = cfg.lose_manager_at_s.is_none_or(|t| now < t);
        if manager_up {
            // Progress in, orders out (as the manager process puts them: each period, once
            // granted), through each forklift's link.
            let progress: Vec<Option<Progress>> = forklifts
                .iter()
                .map(|f| f.mailbox.lock().ok().and_then(|m| m.progress.clone()))
                .collect();
            for line in fleet.step(now, &progress) {
                eprintln!("fleet: {line}");
            }
            let header = Header::new((now * 1e9) as u64, tick, Frame::Map);
            for (f, d) in forklifts.iter().zip(fleet.forklifts()) {
                if d.orders.grant == 0 {
                    continue;
                }
                if let Ok(mut m) = f.mailbox.lock() {
                    m.orders = d.orders.to_msg(header);
                }
            }
        }
        for f in &mut forklifts {
            if let Err(e) = f.ex.tick(&mut observer) {
                error = Some(format!("{}: {e}", f.id));
                break 'run;
            }
        }
        tick += 1;
        if let Ok(b) = board.lock() {
            let fp: Vec<sim::geom::Rect> = b.iter().flatten().copied().collect();
            for (i, a) in fp.iter().enumerate() {
                for c in &fp[i + 1..] {
                    let d = if a.intersects(c) {
                        0.0
                    } else {
                        a.dist_to_rect(c)
                    };
                    min_gap_m = min_gap_m.min(d);
                }
            }
        }
        if !fleet.working() {
            break;
        }
        if manager_up && now - fleet.last_move_s() > STALL_S {
            error = Some(format!(
                "no forklift moved for {STALL_S} s: {}",
                fleet.waits_now()
            ));
            break;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let sim_time_s = tick as f64 * period_s;
    if error.is_none() && fleet.working() {
        error = Some(match cfg.lose_manager_at_s {
            Some(t) if t < sim_time_s => format!("the fleet manager was lost at {t:.1} s"),
            _ => format!("the time limit of {} s was reached", cfg.time_limit_s),
        });
    }
    let mut out = Vec::with_capacity(forklifts.len());
    for (mut f, d) in forklifts.into_iter().zip(fleet.forklifts()) {
        f.ex.stop(&mut observer);
        let world = f.slot.lock().ok().and_then(|mut s| s.take());
        let along_m = f
            .mailbox
            .lock()
            .ok()
            .and_then(|m| m.progress.as_ref().map(|p| p.along_m))
            .unwrap_or(0.0);
        let mut report = match &world {
            Some(w) => w.report(wall),
            None => World::new(&f.scenario).report(wall),
        };
        let clean = report.collisions == 0 && report.corridor_violations == 0;
        report.success = clean && d.done == d.missions;
        report.reason = if report.success {
            format!(
                "{} of {} missions done, nothing touched",
                d.done, d.missions
            )
        } else {
            format!(
                "{} of {} missions done; {} collision steps, {} corridor violations{}",
                d.done,
                d.missions,
                report.collisions,
                report.corridor_violations,
                error.as_ref().map(|e| format!("; {e}")).unwrap_or_default()
            )
        };
        out.push(ForkliftRun {
            robot: f.id,
            report,
            missions: d.missions,
            missions_done: d.done,
            scenario: f.scenario,
            world,
            path_m: d.path_m,
            granted_m: d.orders.limit_m,
            along_m,
            waits: d.waits.clone(),
        });
    }
    Ok(FleetRun {
        forklifts: out,
        sim_time_s,
        error,
        min_gap_m,
    })
}
