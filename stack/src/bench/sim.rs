//! `forkflow bench sim`: the simulator's real-time factor, scenario by scenario, and where the
//! tick goes — each node's compute time per tick and its share of the wall time, the rest being
//! the executor's routing and the run's setup.

use crate::scenario::{NodeTimes, ScenarioRun};

/// One node's part of the tick over a run (or several).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NodeBudget {
    /// The node's id.
    pub id: String,
    /// Median compute time per tick, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Mean, µs.
    pub mean_us: f64,
    /// Its total compute time over the wall time of the run(s), 0..=1.
    pub share: f64,
}

/// Where one run's time went.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Budget {
    /// Ticks run.
    pub ticks: usize,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall time of the run (setup included), s.
    pub wall_s: f64,
    /// Simulated over wall time.
    pub real_time_factor: f64,
    /// The whole graph's compute time per tick (the sum of its nodes'), median, µs.
    pub tick_p50_us: f64,
    /// … 99th percentile, µs.
    pub tick_p99_us: f64,
    /// The nodes, in the graph's order.
    pub nodes: Vec<NodeBudget>,
}

/// The `q`-quantile of `sorted` (ascending): the smallest value with at least `q·n` values at or
/// below it; 0 when empty.
pub fn quantile(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = ((q.clamp(0.0, 1.0) * sorted.len() as f64).ceil() as usize).max(1);
    sorted[rank - 1]
}

fn node_budget(id: &str, samples: &mut [u64], wall_s: f64) -> NodeBudget {
    samples.sort_unstable();
    let total: u64 = samples.iter().sum();
    NodeBudget {
        id: id.to_string(),
        p50_us: quantile(samples, 0.5) as f64 * 1e-3,
        p99_us: quantile(samples, 0.99) as f64 * 1e-3,
        mean_us: if samples.is_empty() {
            0.0
        } else {
            total as f64 * 1e-3 / samples.len() as f64
        },
        share: if wall_s > 0.0 {
            total as f64 * 1e-9 / wall_s
        } else {
            0.0
        },
    }
}

/// Where `run`'s time went.
pub fn budget(run: &ScenarioRun) -> Budget {
    budget_of(run.report.sim_time_s, run.report.wall_time_s, &run.compute)
}

/// The budget of a run of `sim_time_s` simulated seconds in `wall_s`, its nodes' times `compute`.
pub fn budget_of(sim_time_s: f64, wall_s: f64, compute: &[NodeTimes]) -> Budget {
    let ticks = compute.iter().map(|n| n.ns.len()).max().unwrap_or(0);
    let mut per_tick = vec![0u64; ticks];
    for n in compute {
        for (t, &ns) in n.ns.iter().enumerate() {
            per_tick[t] += ns;
        }
    }
    per_tick.sort_unstable();
    Budget {
        ticks,
        sim_time_s,
        wall_s,
        real_time_factor: if wall_s > 0.0 {
            sim_time_s / wall_s
        } else {
            f64::INFINITY
        },
        tick_p50_us: quantile(&per_tick, 0.5) as f64 * 1e-3,
        tick_p99_us: quantile(&per_tick, 0.99) as f64 * 1e-3,
        nodes: compute
            .iter()
            .map(|n| node_budget(&n.id, &mut n.ns.clone(), wall_s))
            .collect(),
    }
}

/// The nodes' budget over several runs of one graph, each its wall time and its nodes' times:
/// every tick of every run pooled, shares of the runs' total wall time. Nodes in the order of the
/// first run.
pub fn pooled(runs: &[(f64, &[NodeTimes])]) -> Vec<NodeBudget> {
    let wall_s: f64 = runs.iter().map(|r| r.0).sum();
    let mut ids: Vec<&str> = Vec::new();
    for r in runs {
        for n in r.1 {
            if !ids.contains(&n.id.as_str()) {
                ids.push(&n.id);
            }
        }
    }
    ids.iter()
        .map(|id| {
            let mut all: Vec<u64> = runs
                .iter()
                .flat_map(|r| r.1.iter().filter(|n| n.id == *id))
                .flat_map(|n| n.ns.iter().copied())
                .collect();
            node_budget(id, &mut all, wall_s)
        })
        .collect()
}

/// The median of `xs` (the mean of the middle two for an even count); `None` when empty.
pub fn median(xs: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = xs.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len().is_multiple_of(2) {
        (v[m - 1] + v[m]) / 2.0
    } else {
        v[m]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn times(nodes: &[(&str, &[u64])]) -> Vec<NodeTimes> {
        nodes
            .iter()
            .map(|(id, ns)| NodeTimes {
                id: id.to_string(),
                ns: ns.to_vec(),
            })
            .collect()
    }

    #[test]
    fn quantiles_of_a_known_sample() {
        let s: Vec<u64> = (1..=100).collect();
        assert_eq!(quantile(&s, 0.5), 50);
        assert_eq!(quantile(&s, 0.99), 99);
        assert_eq!(quantile(&s, 1.0), 100);
        assert_eq!(quantile(&s, 0.0), 1);
        assert_eq!(quantile(&[], 0.5), 0);
    }

    #[test]
    fn a_runs_budget_adds_its_nodes_tick_by_tick() {
        // Two nodes over four ticks, 1 ms of wall time, 0.2 s simulated.
        let r = times(&[
            ("a", &[100_000, 100_000, 100_000, 400_000]),
            ("b", &[0, 0, 50_000, 50_000]),
        ]);
        let b = budget_of(0.2, 1e-3, &r);
        assert_eq!(b.ticks, 4);
        assert!((b.real_time_factor - 200.0).abs() < 1e-9);
        // Per tick: 100, 100, 150, 450 µs.
        assert!((b.tick_p50_us - 100.0).abs() < 1e-9);
        assert!((b.tick_p99_us - 450.0).abs() < 1e-9);
        assert_eq!(b.nodes[0].id, "a");
        // a: 700 µs of 1 000 µs; b: 100 µs.
        assert!((b.nodes[0].share - 0.7).abs() < 1e-9);
        assert!((b.nodes[1].share - 0.1).abs() < 1e-9);
        assert!((b.nodes[0].mean_us - 175.0).abs() < 1e-9);
        assert!((b.nodes[1].p99_us - 50.0).abs() < 1e-9);
    }

    #[test]
    fn pooled_budgets_share_the_total_wall_time() {
        let r1 = times(&[("a", &[500_000])]);
        let r2 = times(&[("a", &[1_500_000]), ("b", &[1_000_000])]);
        let p = pooled(&[(1e-3, &r1), (3e-3, &r2)]);
        assert_eq!(p.len(), 2);
        assert!((p[0].share - 0.5).abs() < 1e-9, "{p:?}");
        assert!((p[1].share - 0.25).abs() < 1e-9, "{p:?}");
        assert!((p[0].p99_us - 1500.0).abs() < 1e-9);
    }

    #[test]
    fn the_median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
