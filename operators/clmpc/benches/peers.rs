//! The tracker's QP solvers side by side on the identical QP, interleaved in one run: one CLMPC
//! cycle at n = 20 over the 240 states of the lateral-offset manoeuvre, each contender in turn
//! for a whole manoeuvre, round after round (the first contender of a round rotates), so a
//! machine whose speed drifts during the run slows every contender alike. Prints each one's
//! per-cycle median and p99, its mean QP iterations, and its median over Clarabel's at 1e-8
//! (without iterative refinement, the tracker's fallback). The tracker's own solver is the
//! banded interior-point method (`BandedIpm`, Clarabel behind it), at the same tolerance.
//!
//! `cargo bench -p clmpc --bench peers` (Clarabel only); `--features osqp` adds OSQP (needs
//! cmake). `PEERS_ROUNDS` sets the rounds (default 30); `PEERS_ONLY=TEXT` keeps the contenders
//! whose name contains it (for a profiler).

mod common;

use std::hint::black_box;
use std::time::Instant;

use clmpc::backend::{Changed, QpView};
use clmpc::{
    BandedIpm, ClarabelBackend, Clmpc, ClmpcInput, ClmpcParams, Pose, QpBackend, QpStatus,
    ReferencePath, Status, Strategy,
};
use common::{CORRIDOR, input, manoeuvre, params};

/// One contender: a cycle that returns its QP iterations and the time spent in the solver (µs).
type Cycle<'a> = Box<dyn FnMut(Pose) -> (u32, f64) + 'a>;

/// A backend that times its solves.
struct Timed<B> {
    inner: B,
    last_us: f64,
}

impl<B: QpBackend> QpBackend for Timed<B> {
    fn solve(&mut self, qp: QpView<'_>, changed: Changed) -> QpStatus {
        let t = Instant::now();
        let status = self.inner.solve(qp, changed);
        self.last_us = t.elapsed().as_secs_f64() * 1e6;
        status
    }
    fn solution(&self) -> &[f64] {
        self.inner.solution()
    }
    fn iterations(&self) -> u32 {
        self.inner.iterations()
    }
}

fn contender<'a, B: QpBackend + 'a>(
    path: &'a ReferencePath,
    p: ClmpcParams,
    backend: B,
) -> Cycle<'a> {
    let timed = Timed {
        inner: backend,
        last_us: 0.0,
    };
    let mut mpc = Clmpc::with_backend(p, timed).expect("the benchmark's parameters are valid");
    Box::new(move |pose| {
        let out = mpc.step(&ClmpcInput {
            pose,
            ..input(path, CORRIDOR)
        });
        assert_eq!(out.status, Status::Solved);
        black_box((out.qp_iterations, mpc.backend().last_us))
    })
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken.
    let rounds: usize = std::env::var("PEERS_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30);
    let path = ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)]).expect("a straight path");
    let poses = manoeuvre(&path);
    let sparse = params(20);
    let update = Strategy::UpdateInPlace;
    #[allow(unused_mut)]
    let mut contenders: Vec<(&str, Cycle<'_>)> = vec![
        (
            "clarabel 1e-8",
            contender(&path, sparse, ClarabelBackend::new(update)),
        ),
        (
            "banded IPM 1e-8 (the tracker's)",
            contender(&path, sparse, BandedIpm::default()),
        ),
        (
            "banded IPM 1e-8, refinement",
            contender(&path, sparse, BandedIpm::default().with_refinement(true)),
        ),
        (
            "banded IPM 1e-5",
            contender(&path, sparse, BandedIpm::default().with_tolerance(1e-5)),
        ),
        (
            "clarabel 1e-8, iterative refinement",
            contender(
                &path,
                sparse,
                ClarabelBackend::with_refinement(update, true),
            ),
        ),
        (
            "clarabel 1e-5",
            contender(
                &path,
                sparse,
                ClarabelBackend::new(update).with_tolerance(1e-5),
            ),
        ),
        (
            "clarabel 1e-5, iterative refinement",
            contender(
                &path,
                sparse,
                ClarabelBackend::with_refinement(update, true).with_tolerance(1e-5),
            ),
        ),
    ];
    #[cfg(feature = "osqp")]
    {
        use clmpc::backend::OsqpBackend;
        let condensed = ClmpcParams {
            formulation: clmpc::Formulation::Condensed,
            ..sparse
        };
        contenders.push((
            "osqp 1e-5, polished",
            contender(&path, sparse, OsqpBackend::with_tolerance(1e-5)),
        ));
        contenders.push((
            "osqp 1e-5, polished, condensed",
            contender(&path, condensed, OsqpBackend::with_tolerance(1e-5)),
        ));
        contenders.push((
            "osqp 1e-8, polished",
            contender(&path, sparse, OsqpBackend::with_tolerance(1e-8)),
        ));
    }
    if let Ok(only) = std::env::var("PEERS_ONLY") {
        contenders.retain(|(name, _)| name.contains(only.as_str()));
    }
    let k = contenders.len();
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); k];
    let mut iterations = vec![0u64; k];
    let mut solver_us: Vec<Vec<f64>> = vec![Vec::new(); k];
    // One untimed manoeuvre each: first builds, caches.
    for (_, cycle) in contenders.iter_mut() {
        for &pose in &poses {
            cycle(pose);
        }
    }
    for round in 0..rounds {
        for j in 0..k {
            let c = (round + j) % k;
            let cycle = &mut contenders[c].1;
            for &pose in &poses {
                let t = Instant::now();
                let (it, qp_us) = cycle(pose);
                times[c].push(t.elapsed().as_secs_f64() * 1e6);
                iterations[c] += u64::from(it);
                solver_us[c].push(qp_us);
            }
        }
    }
    println!(
        "one CLMPC cycle, n = 20, lateral-offset manoeuvre ({} states), {rounds} interleaved rounds",
        poses.len()
    );
    println!(
        "{:<34} {:>10} {:>10} {:>13} {:>11} {:>9}",
        "solver", "p50 µs", "p99 µs", "in solver µs", "iterations", "p50 ratio"
    );
    let mut medians = Vec::new();
    for t in times.iter_mut().chain(solver_us.iter_mut()) {
        t.sort_by(f64::total_cmp);
    }
    for t in &times {
        medians.push(quantile(t, 0.5));
    }
    for (c, (name, _)) in contenders.iter().enumerate() {
        println!(
            "{:<34} {:>10.1} {:>10.1} {:>13.1} {:>11.1} {:>8.2}x",
            name,
            medians[c],
            quantile(&times[c], 0.99),
            quantile(&solver_us[c], 0.5),
            iterations[c] as f64 / times[c].len() as f64,
            medians[c] / medians[0]
        );
    }
}
