//! One scenario through a whole graph, in process and in lockstep: what `forkflow sim` and the
//! end-to-end tests run.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use flow::{Dataflow, Diagnostics, InProcess, NodeIndex, Observer, Operator, Outcome, Registry};
use sim::{Report, Scenario, World};

use sim_bridge::{BridgeParams, MissionParams, MissionSource, SimBridge};

/// How one scenario went.
#[derive(Debug)]
pub struct ScenarioRun {
    /// The simulator's judgement (ground truth), with the wall time filled in.
    pub report: Report,
    /// The world at the end (for pictures and traces).
    pub world: Option<World>,
    /// Ticks run.
    pub ticks: u64,
    /// Set when a node failed and the run was cut short.
    pub error: Option<String>,
    /// Each node's compute time per tick, in the graph's order (`forkflow bench sim`'s budget).
    pub compute: Vec<NodeTimes>,
}

/// One node's compute time in each tick of a run, ns (the in-process executor's measure: its
/// inputs and its tick, without routing).
#[derive(Debug, Clone)]
pub struct NodeTimes {
    /// The node's id.
    pub id: String,
    /// One entry per tick.
    pub ns: Vec<u64>,
}

impl ScenarioRun {
    /// Sim time over wall time.
    pub fn real_time_factor(&self) -> f64 {
        if self.report.wall_time_s > 0.0 {
            self.report.sim_time_s / self.report.wall_time_s
        } else {
            f64::INFINITY
        }
    }
}

pub(crate) fn nodes_of<'a>(df: &'a Dataflow, op: &'a str) -> impl Iterator<Item = NodeIndex> + 'a {
    df.order()
        .iter()
        .copied()
        .filter(move |&i| df.node(i).operator() == Some(op))
}

/// The graph's one node of operator `op`, or the error (at the file) saying how many it has and
/// that `what` needs exactly one ("to simulate", …).
pub fn the_node(df: &Dataflow, op: &str, what: &str) -> Result<NodeIndex, Diagnostics> {
    let found: Vec<NodeIndex> = nodes_of(df, op).collect();
    match found[..] {
        [node] => Ok(node),
        _ => Err(df
            .source()
            .error(format!(
                "the graph needs exactly one `{op}` node {what}, it has {}",
                found.len()
            ))
            .into()),
    }
}

/// The scenario of the graph's one `sim_bridge` node: its `scenario` parameter, relative to the
/// dataflow file (what `forkflow run` simulates).
pub fn graph_scenario(df: &Dataflow) -> Result<Scenario, Diagnostics> {
    let bridge = the_node(df, "sim_bridge", "to simulate")?;
    let p: BridgeParams = df.params(bridge)?;
    let Some(path) = p.scenario else {
        return Err(df
            .error_at_node(
                bridge,
                "the `sim_bridge` node names no `scenario`".to_string(),
            )
            .into());
    };
    Scenario::load(df.resolve_path(&path))
}

/// Cell size of a site map drawn from a world, m (the costmap's).
pub const SITE_MAP_RESOLUTION_M: f64 = 0.05;

/// The site map of `world` for localization: its walls and static boxes (what never moves),
/// drawn in [`SITE_MAP_RESOLUTION_M`] cells with a 1 m margin. The moving boxes are not on it.
pub fn site_map(world: &World) -> Result<localization::OccupancyMap, String> {
    let segs: Vec<(msgs::Point2, msgs::Point2)> =
        world.static_segments().iter().map(|s| (s.a, s.b)).collect();
    let bounds = localization::map::Bounds::around(&segs, 1.0)
        .ok_or_else(|| "the world has no static segment to draw a map from".to_string())?
        .centred_on_multiples(SITE_MAP_RESOLUTION_M);
    localization::map::rasterize(&segs, bounds, SITE_MAP_RESOLUTION_M).map_err(|e| e.to_string())
}

/// Runs `scenario` through the graph `df`: its `sim_bridge` node (exactly one) and its
/// `mission_source` nodes take the scenario, and so do its `route` nodes when the scenario is a
/// route on a road map, and its `localization` nodes localize on the scenario's site map
/// ([`site_map`]) from its start (unless the graph gives an initial pose); every other node is
/// built from `registry`.
pub fn run_scenario(
    df: &Dataflow,
    registry: &Registry,
    scenario: &Scenario,
    observer: &mut dyn Observer,
) -> Result<ScenarioRun, Diagnostics> {
    let bridge = the_node(df, "sim_bridge", "to simulate")?;
    let bp: BridgeParams = df.params(bridge)?;
    let slot: Arc<Mutex<Option<World>>> = Arc::new(Mutex::new(None));
    let mut overrides: Vec<(String, Box<dyn Operator>)> = vec![(
        df.node(bridge).id().to_string(),
        Box::new(SimBridge::new(scenario, bp.period_ms, bp.watchdog_ms).with_slot(slot.clone())),
    )];
    if let Some(r) = &scenario.route {
        for n in nodes_of(df, "route") {
            let mut rp: route::operator::RouteParams = df.params(n)?;
            // The scenario's bin, if it carries one.
            rp.pick = r.pick.clone();
            rp.drop = r.drop.clone();
            let map = roadmap::RoadMap::load(&r.map)?;
            let op = route::operator::for_route(map, &r.from, &r.to, &rp).map_err(|e| {
                df.source()
                    .error(format!("node `{}`: {e}", df.node(n).id()))
            })?;
            overrides.push((df.node(n).id().to_string(), op));
        }
    }
    // Localization on the scenario's own site map, as `forkflow sim --export-map` draws it.
    let mut site = None;
    for n in nodes_of(df, "localization") {
        let mut lp: localization::operator::LocalizationParams = df.params(n)?;
        // Where the truck was set down is known, as an integrator tells a truck where it
        // stands: the scenario's start is the first guess, unless the graph gives one.
        let st = scenario.start;
        lp.filter.initial_pose.get_or_insert([st.x, st.y, st.yaw]);
        let site = site.get_or_insert_with(|| site_map(&World::new(scenario)));
        let op = match site {
            Ok(m) => localization::operator::for_map(m, &lp),
            Err(e) => Err(e.clone()),
        }
        .map_err(|e| {
            df.source()
                .error(format!("node `{}`: {e}", df.node(n).id()))
        })?;
        overrides.push((df.node(n).id().to_string(), op));
    }
    for m in nodes_of(df, "mission_source") {
        let mp: MissionParams = df.params(m)?;
        overrides.push((
            df.node(m).id().to_string(),
            Box::new(MissionSource::new(scenario, mp.repeat_s)),
        ));
    }
    let mut ex = InProcess::with_overrides(df, registry, overrides)?;
    let period_s = bp.period_ms as f64 * 1e-3;
    let max_ticks = (scenario.time_limit_s / period_s).ceil() as u64 + 10;
    let started = Instant::now();
    let outcome = ex.run(max_ticks, observer);
    let wall = started.elapsed().as_secs_f64();
    let world = slot.lock().ok().and_then(|mut s| s.take());
    let compute = ex
        .compute_times()
        .map(|(id, ns)| NodeTimes {
            id: id.to_string(),
            ns: ns.to_vec(),
        })
        .collect();
    let (mut report, error) = judged(outcome, scenario, world.as_ref());
    report.wall_time_s = wall;
    Ok(ScenarioRun {
        report,
        world,
        ticks: ex.ticks(),
        error,
        compute,
    })
}

/// The simulator's judgement of a run that ended with `outcome`: the bridge's report when it
/// ended the run with one; else the world's (or, without one, a fresh world's of `scenario`),
/// never a success, with why the run stopped; and that reason as the run's error.
pub(crate) fn judged(
    outcome: Result<Outcome, flow::RunError>,
    scenario: &Scenario,
    world: Option<&World>,
) -> (Report, Option<String>) {
    let why = match outcome {
        Ok(Outcome::Finished(f)) => match f.report {
            Some(r) => return (*r, None),
            None => {
                let r = fallback(scenario, world, "the bridge ended the run without a report");
                return (r, Some("no report".into()));
            }
        },
        Ok(Outcome::TickLimit(n)) => format!("the run did not end within {n} ticks"),
        Err(e) => e.to_string(),
    };
    (fallback(scenario, world, &why), Some(why))
}

/// The world's report for a run that did not end normally: never a success.
fn fallback(scenario: &Scenario, world: Option<&World>, why: &str) -> Report {
    let mut r = match world {
        Some(w) => w.report(0.0),
        None => World::new(scenario).report(0.0),
    };
    r.success = false;
    r.reason = format!("run stopped: {why}");
    r
}
