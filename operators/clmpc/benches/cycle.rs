//! One CLMPC cycle (projection, tolerances, speed law, q/b, solve, outputs) at n = 20, 40, 80
//! steps over the 2 m horizon: Clarabel updated in place (beside it the same with Clarabel's
//! default iterative refinement of its KKT solves), Clarabel rebuilt every cycle (both in
//! the sparse and the condensed formulation), and (with `--features osqp`) OSQP updated in place
//! and warm-started.
//!
//! Two workloads:
//! - `fixed`: one state of the lateral-offset manoeuvre against the wall (y = 0.8 m,
//!   θ = −0.1 rad in a 3 m corridor, rear-corner constraints active), the same every cycle —
//!   which flatters a warm-started solver (OSQP);
//! - `manoeuvre`: the 240 states of the whole lateral-offset run (1 m offset, 12 s at 20 Hz),
//!   one per cycle, in order, as the controller meets them.
//!
//! A dynamic-corridor case (free-space probe) is measured at n = 20.

mod common;

use clmpc::{
    BandedIpm, ClarabelBackend, Clmpc, ClmpcInput, ClmpcParams, Corridor, Formulation, Pose,
    QpBackend, ReferencePath, Status, Strategy,
};
use common::{CORRIDOR, input, manoeuvre, params};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench_backend<B: QpBackend>(
    c: &mut Criterion,
    group: &str,
    formulation: Formulation,
    make: impl Fn() -> B,
    path: &ReferencePath,
    poses: &[Pose],
) {
    let mut g = c.benchmark_group(group);
    for n in [20, 40, 80] {
        let p = ClmpcParams {
            formulation,
            ..params(n)
        };
        let mut mpc = Clmpc::with_backend(p, make()).unwrap();
        let inp = input(path, CORRIDOR);
        let out = mpc.step(&inp);
        assert_eq!(out.status, Status::Solved, "{group} n = {n}");
        g.bench_with_input(BenchmarkId::new("fixed", n), &n, |b, _| {
            b.iter(|| black_box(mpc.step(black_box(&inp))))
        });
        let mut mpc = Clmpc::with_backend(p, make()).unwrap();
        let mut i = 0;
        let mut iterations = 0;
        for &pose in poses {
            let out = mpc.step(&ClmpcInput { pose, ..inp });
            assert_eq!(out.status, Status::Solved, "{group} n = {n}");
            iterations += out.qp_iterations;
        }
        eprintln!(
            "{group} n = {n}: fixed state {} iterations, manoeuvre {:.1} iterations on average",
            out.qp_iterations,
            f64::from(iterations) / poses.len() as f64
        );
        g.bench_with_input(BenchmarkId::new("manoeuvre", n), &n, |b, _| {
            b.iter(|| {
                let pose = poses[i % poses.len()];
                i += 1;
                black_box(mpc.step(black_box(&ClmpcInput { pose, ..inp })))
            })
        });
    }
    g.finish();
}

fn cycle(c: &mut Criterion) {
    let path = ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)]).unwrap();
    let poses = manoeuvre(&path);
    let update = || ClarabelBackend::new(Strategy::UpdateInPlace);
    let rebuild = || ClarabelBackend::new(Strategy::Rebuild);
    let sparse = Formulation::Sparse;
    let condensed = Formulation::Condensed;
    bench_backend(
        c,
        "sparse/banded_ipm",
        sparse,
        BandedIpm::default,
        &path,
        &poses,
    );
    bench_backend(c, "sparse/clarabel_update", sparse, update, &path, &poses);
    // The baseline: Clarabel's own default, iterative refinement of every KKT solve.
    let refined = || ClarabelBackend::with_refinement(Strategy::UpdateInPlace, true);
    bench_backend(
        c,
        "sparse/clarabel_update_refined",
        sparse,
        refined,
        &path,
        &poses,
    );
    bench_backend(c, "sparse/clarabel_rebuild", sparse, rebuild, &path, &poses);
    bench_backend(
        c,
        "condensed/clarabel_update",
        condensed,
        update,
        &path,
        &poses,
    );
    bench_backend(
        c,
        "condensed/clarabel_rebuild",
        condensed,
        rebuild,
        &path,
        &poses,
    );
    #[cfg(feature = "osqp")]
    {
        let osqp = clmpc::backend::OsqpBackend::default;
        bench_backend(c, "sparse/osqp_update", sparse, osqp, &path, &poses);
        // The same tolerance both ways: Clarabel at OSQP's 1e-5, OSQP at Clarabel's 1e-8.
        let clarabel_1e5 = || ClarabelBackend::new(Strategy::UpdateInPlace).with_tolerance(1e-5);
        bench_backend(
            c,
            "sparse/clarabel_update_tol1e-5",
            sparse,
            clarabel_1e5,
            &path,
            &poses,
        );
        let osqp_1e8 = || clmpc::backend::OsqpBackend::with_tolerance(1e-8);
        bench_backend(
            c,
            "sparse/osqp_update_tol1e-8",
            sparse,
            osqp_1e8,
            &path,
            &poses,
        );
        bench_backend(c, "condensed/osqp_update", condensed, osqp, &path, &poses);
    }

    // Dynamic corridor: a free-space probe stepping 1 cm through an analytic map.
    let space = |from: (f64, f64), dir: (f64, f64), max_m: f64| -> f64 {
        let mut d = 0.0;
        while d < max_m {
            let (x, y) = (from.0 + d * dir.0, from.1 + d * dir.1);
            if y.abs() >= 1.5 || ((4.0..4.5).contains(&x) && y < -0.6) {
                return d;
            }
            d += 0.01;
        }
        max_m
    };
    let mut mpc = Clmpc::new(params(20)).unwrap();
    let inp = input(&path, Corridor::FreeSpace(&space));
    assert_eq!(mpc.step(&inp).status, Status::Solved);
    c.bench_function("sparse/clarabel_update_free_space/20", |b| {
        b.iter(|| black_box(mpc.step(black_box(&inp))))
    });
}

criterion_group!(benches, cycle);
criterion_main!(benches);
