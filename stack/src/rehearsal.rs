//! A rehearsal through a whole graph, in process and in lockstep: what [`crate::run_scenario`]
//! is for the simulated forklift, for a graph whose bridge is a `can_bridge` on the virtual bus.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use can_bridge::BridgeStats;
use flow::{Dataflow, Diagnostics, InProcess, NodeContext, Observer, Operator};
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

/// Runs the graph `df` — whose `can_bridge` node (exactly one) is on the virtual bus — until the
/// bridge's world ends the run, every other node built from `registry`.
pub fn run_rehearsal(
    df: &Dataflow,
    registry: &flow::Registry,
    observer: &mut dyn Observer,
) -> Result<Rehearsal, Diagnostics> {
    let node = crate::scenario::the_node(df, "can_bridge", "to rehearse")?;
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
    let scenario = bridge.plant().drive().world().scenario().clone();
    let overrides: Vec<(String, Box<dyn Operator>)> =
        vec![(df.node(node).id().to_string(), Box::new(bridge))];
    let mut ex = InProcess::with_overrides(df, registry, overrides)?;
    let max_ticks = (scenario.time_limit_s / period_s).ceil() as u64 + 10;
    let started = Instant::now();
    let outcome = ex.run(max_ticks, observer);
    let wall = started.elapsed().as_secs_f64();
    let world = slot.lock().ok().and_then(|mut s| s.take());
    let stats = stats.lock().map(|s| *s).unwrap_or_default();
    let drive = drive_stats.lock().map(|s| *s).unwrap_or_default();
    let (mut report, error) = crate::scenario::judged(outcome, &scenario, world.as_ref());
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
