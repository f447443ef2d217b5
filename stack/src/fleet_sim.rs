//! Several forklifts in one simulated world, each driven by its own whole stack, sharing the
//! corridors of a road map under one fleet manager: what `forkflow sim --map … --fleet N` runs.
//!
//! Each forklift is its own in-process graph (the dataflow's nodes; its `sim_bridge` on a world
//! of the whole map, its `route` node driven by the fleet manager), all stepped in lockstep, tick
//! by tick. Every bridge posts its footprint on a shared board after its step and sees the
//! others' before the next: each forklift's lidar sees the others, and touching one is a
//! collision. The fleet manager ([`fleet::FleetManager`]) grants each forklift a timetable for
//! its mission (home → pick station → drop station → home); [`fleet::Exec`] carries the
//! timetables out in their order, telling each forklift how far it may drive now.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use flow::{Dataflow, Diagnostics, InProcess, NodeIndex, Operator, Registry};
use roadmap::RoadMap;
use route::{Exchange, Link};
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

struct Forklift {
    id: String,
    ex: InProcess,
    link: Link,
    slot: WorldSlot,
    scenario: Scenario,
}

/// Runs the fleet: every forklift through the graph `df` (its `sim_bridge` and `route` nodes
/// taken over, every other node built from `registry`).
pub fn run_fleet(
    df: &Dataflow,
    registry: &Registry,
    cfg: &FleetSim,
) -> Result<FleetRun, Diagnostics> {
    let bridge = node_of(df, "sim_bridge")?;
    let route_node = node_of(df, "route")?;
    let bp: BridgeParams = df.params(bridge)?;
    let rp: route::operator::RouteParams = df.params(route_node)?;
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
        let link: Link = Arc::new(Mutex::new(Exchange::default()));
        let slot: WorldSlot = Arc::new(Mutex::new(None));
        let op = route::operator::for_fleet(map.clone(), home, link.clone(), &rp)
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
            (df.node(route_node).id().to_string(), op),
        ];
        let ex = InProcess::with_overrides(df, registry, overrides)?;
        forklifts.push(Forklift {
            id,
            ex,
            link,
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
            // Progress in, orders out, through each forklift's exchange.
            let progress: Vec<Option<roadmap::orders::Progress>> = forklifts
                .iter()
                .map(|f| f.link.lock().ok().map(|x| x.progress.clone()))
                .collect();
            for line in fleet.step(now, &progress) {
                eprintln!("fleet: {line}");
            }
            for (f, d) in forklifts.iter().zip(fleet.forklifts()) {
                if let Ok(mut x) = f.link.lock() {
                    x.orders = d.orders.clone();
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
        let along_m = f.link.lock().map_or(0.0, |x| x.progress.along_m);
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
