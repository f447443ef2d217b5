//! `forkflow bench fleet`: the fleet simulation on generated factory graphs, with the
//! reservations and with collisions ignored, side by side.

use std::time::Instant;

use roadmap::generate::factory_grid;

use crate::manager::FleetError;
use crate::sim::{Mode, SimConfig, run};

/// What to run: every (nodes, robots) case for `hours` simulated hours.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchConfig {
    /// (map size asked of [`factory_grid`], robots) per row.
    pub cases: Vec<(usize, usize)>,
    /// Simulated time per case, h.
    pub hours: f64,
    /// Seed of the maps, start positions and missions.
    pub seed: u64,
}

impl BenchConfig {
    /// The table: 1k and 10k nodes, 10 / 50 / 100 robots, 8 h.
    pub fn full() -> Self {
        let mut cases = Vec::new();
        for nodes in [1000, 10_000] {
            for robots in [10, 50, 100] {
                cases.push((nodes, robots));
            }
        }
        Self {
            cases,
            hours: 8.0,
            seed: 7,
        }
    }

    /// A small run for tests: 1k nodes, 10 robots, 1 h.
    pub fn quick() -> Self {
        Self {
            cases: vec![(1000, 10)],
            hours: 1.0,
            seed: 7,
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BenchRow {
    /// Nodes of the generated map.
    pub nodes: usize,
    /// Robots.
    pub robots: usize,
    /// Simulated time, h.
    pub hours: f64,
    /// Missions finished per simulated hour, with reservations.
    pub missions_per_hour: f64,
    /// Mean waiting time per mission (refusals and waits at nodes), s.
    pub mean_wait_s: f64,
    /// 99th percentile of the waiting time, s.
    pub p99_wait_s: f64,
    /// Conflicts the checker found in the reserved run (must be 0).
    pub conflicts: u64,
    /// Stalls of the reserved run (must be 0).
    pub deadlocks: u64,
    /// Requests to the manager.
    pub decisions: u64,
    /// Refused requests.
    pub refusals: u64,
    /// Longest time a robot waited for a grant, s.
    pub max_refused_s: f64,
    /// Reservation decision time, median, ms.
    pub decision_p50_ms: f64,
    /// Reservation decision time, 99th percentile, ms.
    pub decision_p99_ms: f64,
    /// Reservation decision time, maximum, ms.
    pub decision_max_ms: f64,
    /// Shortest-route query time (A*), median, ms.
    pub route_p50_ms: f64,
    /// Shortest-route query time, 99th percentile, ms.
    pub route_p99_ms: f64,
    /// Missions per hour of the same fleet with collisions ignored.
    pub ignored_missions_per_hour: f64,
    /// Conflicts the checker found with collisions ignored.
    pub ignored_conflicts: u64,
    /// `missions_per_hour / ignored_missions_per_hour` (goal: at least 0.8).
    pub throughput_ratio: f64,
    /// `1 - throughput_ratio`: the throughput safety costs.
    pub safety_cost: f64,
    /// Wall time of both runs, s.
    pub wall_s: f64,
}

/// One row: `nodes` asked of [`factory_grid`], `robots`, `hours`, `seed`.
pub fn bench_case(
    nodes: usize,
    robots: usize,
    hours: f64,
    seed: u64,
) -> Result<BenchRow, FleetError> {
    let t0 = Instant::now();
    let map = factory_grid(nodes, seed);
    let cfg = SimConfig {
        robots,
        hours,
        seed,
        ..SimConfig::default()
    };
    let safe = run(&map, &cfg, Mode::Reserved)?.report;
    let free = run(&map, &cfg, Mode::Ignored)?.report;
    let ratio = if free.missions_per_hour > 0.0 {
        safe.missions_per_hour / free.missions_per_hour
    } else {
        0.0
    };
    Ok(BenchRow {
        nodes: map.nodes.len(),
        robots,
        hours,
        missions_per_hour: safe.missions_per_hour,
        mean_wait_s: safe.mean_wait_s,
        p99_wait_s: safe.p99_wait_s,
        conflicts: safe.conflicts.total(),
        deadlocks: safe.deadlocks,
        decisions: safe.decisions,
        refusals: safe.refusals,
        max_refused_s: safe.max_refused_s,
        decision_p50_ms: safe.decision_p50_ms,
        decision_p99_ms: safe.decision_p99_ms,
        decision_max_ms: safe.decision_max_ms,
        route_p50_ms: free.route_p50_ms,
        route_p99_ms: free.route_p99_ms,
        ignored_missions_per_hour: free.missions_per_hour,
        ignored_conflicts: free.conflicts.total(),
        throughput_ratio: ratio,
        safety_cost: 1.0 - ratio,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Every case of `cfg`, in order.
pub fn bench(cfg: &BenchConfig) -> Result<Vec<BenchRow>, FleetError> {
    cfg.cases
        .iter()
        .map(|&(n, r)| bench_case(n, r, cfg.hours, cfg.seed))
        .collect()
}
