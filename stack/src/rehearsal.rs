//! A rehearsal through a whole graph, in process and in lockstep: what [`crate::run_scenario`]
//! is for the simulated forklift, for a graph whose bridge is a `can_bridge` on the virtual bus.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use can_bridge::BridgeStats;
use flow::{Dataflow, Diagnostics, InProcess, NodeContext, NodeIndex, Observer, Operator, Outcome};
use sim::{Report, World};

use can_rehearsal::{DriveStats, build_bridge};

/// How one rehearsal went.
#[derive(Debug)]
pub struct Rehearsal {
    /// The simulator's judgement (ground truth), with the wall time filled in.
    pub report: Report,
    /// The world at the end (for pictures and traces).
    pub world: Option<World>,
    /// Ticks run.
    pub ticks: u64,
    /// Set when a node failed or the run did not end.
    pub error: Option<String>,
    /// What the bridge saw and did.
    pub stats: BridgeStats,
    /// What the simulated drive saw and did.
    pub drive: DriveStats,
}

impl Rehearsal {
    /// Sim time over wall time.
    pub fn real_time_factor(&self) -> f64 {
        if self.report.wall_time_s > 0.0 {
            self.report.sim_time_s / self.report.wall_time_s
        } else {
            f64::INFINITY
        }
    }
}

/// Runs the graph `df` — whose `can_bridge` node (exactly one) is on the virtual bus — until the
/// bridge's world ends the run, every other node built from `registry`.
pub fn run_rehearsal(
    df: &Dataflow,
    registry: &flow::Registry,
    observer: &mut dyn Observer,
) -> Result<Rehearsal, Diagnostics> {
    let bridges: Vec<NodeIndex> = df
        .order()
        .iter()
        .copied()
        .filter(|&i| df.node(i).operator() == Some("can_bridge"))
        .collect();
    let [node] = bridges[..] else {
        return Err(df
            .source()
            .error(format!(
                "the graph needs exactly one `can_bridge` node to rehearse, it has {}",
                bridges.len()
            ))
            .into());
    };
    let ctx = NodeContext { dataflow: df, node };
    let setup = can_bridge::setup(&ctx)?;
    if setup.params.bus != can_bridge::BusKind::Virtual {
        return Err(ctx
            .error(format!(
                "node `{}`: a rehearsal needs `bus: virtual`",
                ctx.id()
            ))
            .into());
    }
    let period_s = setup.cfg.period_ms as f64 * 1e-3;
    let slot: Arc<Mutex<Option<World>>> = Arc::new(Mutex::new(None));
    let stats = Arc::new(Mutex::new(BridgeStats::default()));
    let drive_stats = Arc::new(Mutex::new(DriveStats::default()));
    let mut bridge = build_bridge(&ctx, setup)?.with_stats(stats.clone());
    bridge.plant_mut().set_slot(slot.clone());
    bridge.plant_mut().set_stats(drive_stats.clone());
    let time_limit_s = bridge.plant().drive().world().scenario().time_limit_s;
    let overrides: Vec<(String, Box<dyn Operator>)> =
        vec![(df.node(node).id().to_string(), Box::new(bridge))];
    let mut ex = InProcess::with_overrides(df, registry, overrides)?;
    let max_ticks = (time_limit_s / period_s).ceil() as u64 + 10;
    let started = Instant::now();
    let outcome = ex.run(max_ticks, observer);
    let wall = started.elapsed().as_secs_f64();
    let world = slot.lock().ok().and_then(|mut s| s.take());
    let stats = stats.lock().map(|s| *s).unwrap_or_default();
    let drive = drive_stats.lock().map(|s| *s).unwrap_or_default();
    let (mut report, error) = match outcome {
        Ok(Outcome::Finished(f)) => match f.report.map(serde_json::from_value::<Report>) {
            Some(Ok(r)) => (r, None),
            _ => (
                fallback(world.as_ref(), "the bridge ended the run without a report"),
                Some("no report".into()),
            ),
        },
        Ok(Outcome::TickLimit(n)) => {
            let why = format!("the run did not end within {n} ticks");
            (fallback(world.as_ref(), &why), Some(why))
        }
        Err(e) => {
            let why = e.to_string();
            (fallback(world.as_ref(), &why), Some(why))
        }
    };
    report.wall_time_s = wall;
    Ok(Rehearsal {
        report,
        world,
        ticks: ex.ticks(),
        error,
        stats,
        drive,
    })
}

/// The world's report for a run that did not end normally: never a success.
fn fallback(world: Option<&World>, why: &str) -> Report {
    let mut r = match world {
        Some(w) => w.report(0.0),
        None => Report {
            scenario: String::new(),
            success: false,
            reason: String::new(),
            collisions: 0,
            corridor_violations: 0,
            distance_m: 0.0,
            avoid_distance_m: 0.0,
            avoid_time_s: 0.0,
            energy_j: 0.0,
            cumulative_yaw_rad: 0.0,
            min_clearance_m: None,
            max_lateral_error_m: 0.0,
            sim_time_s: 0.0,
            wall_time_s: 0.0,
            states: Vec::new(),
            watchdog_stops: Vec::new(),
            pickups: 0,
            deliveries: 0,
        },
    };
    r.success = false;
    r.reason = format!("run stopped: {why}");
    r
}
