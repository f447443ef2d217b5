//! Closed-loop behaviour on the paper's tuning experiment (section 4.2.1): a straight 20 m
//! corridor 3 m wide, 1 m initial lateral offset, 1 m/s, 20 Hz, exact unicycle kinematics.

use clmpc::{
    Clmpc, ClmpcInput, ClmpcParams, Corridor, Direction, Footprint, Pose, ReferencePath, Status,
};

const DT: f64 = 0.05;
const HALF_WIDTH: f64 = 1.5;

/// Exact unicycle over `dt` with constant `v`, `omega`.
fn integrate(p: Pose, v: f64, omega: f64, dt: f64) -> Pose {
    let yaw1 = p.yaw_rad + omega * dt;
    let (x, y) = if omega.abs() < 1e-12 {
        (
            p.x_m + v * dt * p.yaw_rad.cos(),
            p.y_m + v * dt * p.yaw_rad.sin(),
        )
    } else {
        let r = v / omega;
        (
            p.x_m + r * (yaw1.sin() - p.yaw_rad.sin()),
            p.y_m - r * (yaw1.cos() - p.yaw_rad.cos()),
        )
    };
    Pose {
        x_m: x,
        y_m: y,
        yaw_rad: yaw1,
    }
}

/// Figures of one run.
#[derive(Debug)]
struct Run {
    /// First time after which |y| stays inside the settling band (5 cm unless told), s.
    settle_s: f64,
    /// Largest excursion past the centre line, m (≥ 0).
    overshoot_m: f64,
    /// Peak |θ|, rad.
    theta_peak: f64,
    /// Peak |lateral| of any true corner, m.
    corner_peak_m: f64,
    /// Peak |lateral| of the rear (fork) corners, m.
    rear_corner_peak_m: f64,
    /// Final |y|, m.
    final_y: f64,
    /// Number of yaw-rate sign changes of the command (oscillation).
    omega_sign_changes: usize,
    /// Number of cycles not `Solved`.
    not_solved: usize,
    /// Peak |ω|, rad/s.
    omega_peak: f64,
}

fn run(params: ClmpcParams, direction: Direction, y0: f64, seconds: f64) -> Run {
    run_with(params, direction, y0, seconds, Actuator::IDEAL, 0.05)
}

/// [`run`] with its own settling band, m.
fn run_to(params: ClmpcParams, direction: Direction, y0: f64, seconds: f64, band_m: f64) -> Run {
    run_with(params, direction, y0, seconds, Actuator::IDEAL, band_m)
}

/// A crude base: the yaw rate follows the command through a first-order lag, after a delay
/// of whole cycles.
#[derive(Clone, Copy)]
struct Actuator {
    lag_s: f64,
    delay_cycles: usize,
}

impl Actuator {
    const IDEAL: Actuator = Actuator {
        lag_s: 0.0,
        delay_cycles: 0,
    };
}

fn run_with(
    params: ClmpcParams,
    direction: Direction,
    y0: f64,
    seconds: f64,
    act: Actuator,
    band_m: f64,
) -> Run {
    let mut queue = std::collections::VecDeque::from(vec![0.0; act.delay_cycles]);
    let mut omega_actual = 0.0;
    let mut mpc = Clmpc::new(params).unwrap();
    let fp = Footprint::new(params.front_m, params.rear_m, params.width_m);
    let sign = if direction == Direction::Forward {
        1.0
    } else {
        -1.0
    };
    // The path runs along +x in the direction of travel; in reverse the robot faces −x.
    let path = ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)]).unwrap();
    let mut pose = Pose {
        x_m: 0.0,
        y_m: y0,
        yaw_rad: if direction == Direction::Forward {
            0.0
        } else {
            std::f64::consts::PI
        },
    };
    let mut v_meas = sign * params.cruise_mps;
    let steps = (seconds / DT).round() as usize;
    let mut last_big = 0.0;
    let mut r = Run {
        settle_s: f64::NAN,
        overshoot_m: 0.0,
        theta_peak: 0.0,
        corner_peak_m: 0.0,
        rear_corner_peak_m: 0.0,
        final_y: 0.0,
        omega_sign_changes: 0,
        not_solved: 0,
        omega_peak: 0.0,
    };
    let mut last_omega_sign = 0.0;
    for i in 0..steps {
        let t = i as f64 * DT;
        let out = mpc.step(&ClmpcInput {
            pose,
            speed_mps: v_meas,
            path: Some(&path),
            direction,
            dt_s: DT,
            corridor: Corridor::Constant {
                left_m: HALF_WIDTH,
                right_m: HALF_WIDTH,
            },
            cost_ahead: 0,
        });
        if out.status != Status::Solved {
            r.not_solved += 1;
        }
        let w = out.command.omega_radps;
        if w.abs() > 1e-3 {
            if last_omega_sign != 0.0 && w.signum() != last_omega_sign {
                r.omega_sign_changes += 1;
            }
            last_omega_sign = w.signum();
        }
        r.omega_peak = r.omega_peak.max(w.abs());
        let e = out.error.unwrap();
        if e.lateral_m.abs() >= band_m {
            last_big = t + DT;
        }
        r.overshoot_m = r.overshoot_m.max(-e.lateral_m * y0.signum());
        r.theta_peak = r.theta_peak.max(e.heading_rad.abs());
        // True corners of the body (front at +front_m along the robot's yaw).
        let (s, c) = pose.yaw_rad.sin_cos();
        for (lon, rear) in [(fp.front_m, false), (-fp.rear_m, true)] {
            for lat in [0.5 * fp.width_m, -0.5 * fp.width_m] {
                let cy = pose.y_m + lon * s + lat * c;
                r.corner_peak_m = r.corner_peak_m.max(cy.abs());
                if rear {
                    r.rear_corner_peak_m = r.rear_corner_peak_m.max(cy.abs());
                }
                if act.delay_cycles == 0 && act.lag_s == 0.0 {
                    assert!(
                        cy.abs() <= HALF_WIDTH + 1e-9,
                        "t = {t:.2}: corner at {cy:.4} m outside the corridor"
                    );
                }
            }
        }
        queue.push_back(w);
        let w_cmd = queue.pop_front().unwrap_or(0.0);
        omega_actual = if act.lag_s > 0.0 {
            omega_actual + (w_cmd - omega_actual) * (1.0 - (-DT / act.lag_s).exp())
        } else {
            w_cmd
        };
        pose = integrate(pose, out.command.v_mps, omega_actual, DT);
        v_meas = out.command.v_mps;
    }
    r.settle_s = last_big;
    r.final_y = pose.y_m.abs();
    r
}

fn print(name: &str, r: &Run) {
    println!(
        "{name}: settle {:.2} s, overshoot {:.3} m, |θ| peak {:.3} rad, corner peak {:.4} m \
         (rear {:.4} m), |ω| peak {:.3} rad/s, ω sign changes {}, final |y| {:.4} m, not solved {}",
        r.settle_s,
        r.overshoot_m,
        r.theta_peak,
        r.corner_peak_m,
        r.rear_corner_peak_m,
        r.omega_peak,
        r.omega_sign_changes,
        r.final_y,
        r.not_solved
    );
}

#[test]
fn lateral_offset_converges_like_the_reference() {
    let r = run(ClmpcParams::default(), Direction::Forward, 1.0, 12.0);
    print("paper gains 2.2/4.0, λ = 1", &r);
    assert_eq!(r.not_solved, 0);
    assert!(r.final_y < 0.05);
    assert!(r.overshoot_m < 0.03, "overshoot {}", r.overshoot_m);
    // What the geometry says: turning back toward the path swings the tail out, so the rear
    // corner starts at y0 + W/2 = 1.0 + 0.40 = 1.40 m and must go beyond it, but never beyond the
    // corridor's half width (the corner rows, eq. 4–5; every step is checked in `run`).
    assert!(
        r.rear_corner_peak_m > 1.0 + 0.40 && r.rear_corner_peak_m <= HALF_WIDTH + 1e-9,
        "rear {}",
        r.rear_corner_peak_m
    );
    // This implementation's own figures on this run, kept as a guard against regressions (they
    // are not the paper's, which gives none for this run): settles in 5.8 s, |θ| peaks at
    // 0.33 rad, the rear corner at 1.477 m. At 1 m the yaw-rate bound (|u₀| would be 1.06) and
    // the rear corner's rows bind, so the linear law cannot predict them;
    // `small_offset_follows_the_linear_model` derives the figures where nothing binds.
    assert!((r.settle_s - 5.8).abs() < 0.6, "settle {}", r.settle_s);
    assert!(
        (r.theta_peak - 0.33).abs() < 0.04,
        "θ peak {}",
        r.theta_peak
    );
    assert!(
        (r.rear_corner_peak_m - 1.477).abs() < 0.02,
        "rear {}",
        r.rear_corner_peak_m
    );
}

/// The unconstrained receding-horizon law of the condensed QP, written again from its cost
/// (qp.rs's doc, the note's eq. 3): with `x_{k+1} = A x_k + B u_k` over steps of Δs,
/// `J = Σ_{k=1..n} x_kᵀ Q x_k + λ Σ_{k=0..n−1} u_k²` on a straight path is minimised by
/// `U* = −(ℬᵀQℬ + λI)⁻¹ ℬᵀQ𝒜 x₀`, and the controller applies the first row: `u₀ = −K x₀`.
fn unconstrained_gain(p: &ClmpcParams) -> nalgebra::RowVector2<f64> {
    use nalgebra::{DMatrix, Matrix2, Vector2};
    let n = (p.horizon_m / p.step_m).round() as usize;
    let ds = p.step_m;
    let a = Matrix2::new(1.0, ds, 0.0, 1.0);
    let b = Vector2::new(0.5 * ds * ds, ds);
    let mut big_a = DMatrix::zeros(2 * n, 2);
    let mut big_b = DMatrix::zeros(2 * n, n);
    let mut q = DMatrix::zeros(2 * n, 2 * n);
    for k in 0..n {
        let ak = a.pow(k as u32 + 1);
        big_a.view_mut((2 * k, 0), (2, 2)).copy_from(&ak);
        for j in 0..=k {
            let blk = a.pow((k - j) as u32) * b;
            big_b.view_mut((2 * k, j), (2, 1)).copy_from(&blk);
        }
        q[(2 * k, 2 * k)] = p.k_p;
        q[(2 * k + 1, 2 * k + 1)] = p.k_d;
    }
    let h = big_b.transpose() * &q * &big_b + DMatrix::identity(n, n) * p.lambda;
    let g = big_b.transpose() * &q * &big_a;
    let gain = h.lu().solve(&g).expect("ℬᵀQℬ + λI is positive definite");
    nalgebra::RowVector2::new(gain[(0, 0)], gain[(0, 1)])
}

#[test]
fn small_offset_follows_the_linear_model() {
    // Where no constraint binds (0.2 m off in the 3 m corridor: |u₀| ≈ 0.2 K_y stays under the
    // yaw-rate bound, the corners stay 0.5 m inside the walls) and |θ| is small, the controller
    // is the linear law u = −K x, applied each 20 Hz cycle over v·Δt = 0.05 m of path. The
    // linear closed loop x_{j+1} = (A(0.05) − B(0.05) K) x_j then predicts the run: the time
    // to settle within 1 cm (5 % of the offset), the |θ| peak, and the rear corner's swing
    // y − D_r θ + W/2 (the tail goes out as the nose turns back).
    use nalgebra::{Matrix2, Vector2};
    let params = ClmpcParams::default();
    let k = unconstrained_gain(&params);
    let step = params.cruise_mps * DT;
    let a = Matrix2::new(1.0, step, 0.0, 1.0);
    let b = Vector2::new(0.5 * step * step, step);
    let closed = a - b * k;
    let y0 = 0.2;
    let mut x: Vector2<f64> = Vector2::new(y0, 0.0);
    let (mut settle, mut theta_peak, mut rear_peak) = (0.0, 0.0_f64, 0.0_f64);
    for j in 0..400 {
        if x[0].abs() >= 0.01 {
            settle = (j + 1) as f64 * DT;
        }
        theta_peak = theta_peak.max(x[1].abs());
        rear_peak = rear_peak.max(x[0] - params.rear_m * x[1] + 0.5 * params.width_m);
        x = closed * x;
    }
    let eig = closed.complex_eigenvalues();
    let slowest = eig.iter().map(|e| e.norm()).fold(0.0, f64::max);
    println!(
        "linear model: K = [{:.3}, {:.3}], closed-loop |eig| ≤ {slowest:.4} per cycle, \
         settles in {settle:.2} s, |θ| peak {theta_peak:.4} rad, rear corner {rear_peak:.4} m",
        k[0], k[1]
    );
    assert!(slowest < 1.0, "the linear closed loop is unstable: {eig:?}");
    assert!(
        k[0] * y0 < params.max_yaw_rate_radps,
        "the bound would bind"
    );

    let r = run_to(params, Direction::Forward, y0, 12.0, 0.01);
    print("CLMPC, 0.2 m", &r);
    assert_eq!(r.not_solved, 0);
    assert!(
        (r.settle_s - settle).abs() <= 2.0 * DT + 1e-9,
        "settles in {} s, the model says {settle} s",
        r.settle_s
    );
    assert!(
        (r.theta_peak - theta_peak).abs() <= 0.05 * theta_peak,
        "|θ| peak {} rad, the model says {theta_peak}",
        r.theta_peak
    );
    assert!(
        (r.rear_corner_peak_m - rear_peak).abs() <= 0.005,
        "rear corner {} m, the model says {rear_peak}",
        r.rear_corner_peak_m
    );
}

#[test]
fn lambda_sweep() {
    // λ weighs the control (the curvature off the path's) against the errors: a heavier λ must
    // steer more gently — a lower |ω| and |θ| peak — and so converge no faster, on every step of
    // the sweep; each still converges, and every QP is solved.
    let rows: Vec<(f64, Run)> = [0.1, 1.0, 5.0]
        .into_iter()
        .map(|lambda| {
            let p = ClmpcParams {
                lambda,
                ..ClmpcParams::default()
            };
            let r = run(p, Direction::Forward, 1.0, 12.0);
            print(&format!("λ = {lambda}"), &r);
            (lambda, r)
        })
        .collect();
    for (lambda, r) in &rows {
        assert_eq!(r.not_solved, 0, "λ = {lambda}");
        assert!(r.final_y < 0.05, "λ = {lambda}: {r:?}");
    }
    for w in rows.windows(2) {
        let ((l0, a), (l1, b)) = (&w[0], &w[1]);
        assert!(
            b.omega_peak < a.omega_peak,
            "|ω| peak at λ {l1} ≥ at λ {l0}"
        );
        assert!(
            b.theta_peak < a.theta_peak,
            "|θ| peak at λ {l1} ≥ at λ {l0}"
        );
        assert!(b.settle_s >= a.settle_s, "λ {l1} settles before λ {l0}");
    }
}

#[test]
fn paper_gains_beat_the_stiff_gains() {
    let stiff = ClmpcParams {
        k_p: 20.0,
        k_d: 60.0,
        ..ClmpcParams::default()
    };
    let paper = ClmpcParams::default();
    // Ideal base: neither oscillates; the paper's gains settle faster (k_d/k_p = 3 makes the
    // stiff set favour heading over lateral error).
    let a = run(paper, Direction::Forward, 1.0, 12.0);
    let b = run(stiff, Direction::Forward, 1.0, 12.0);
    print("ideal, 2.2/4.0", &a);
    print("ideal, 20/60", &b);
    assert!(a.settle_s + 1.0 < b.settle_s);
    assert!(b.omega_sign_changes <= 1);
    // A base with lag and delay (unmodelled by the MPC): the stiff gains ring, as on the real
    // robot (section 4.2.1); the paper's stay calm.
    let mut rows = Vec::new();
    for (lag_s, delay_cycles) in [(0.1, 1), (0.2, 2), (0.3, 2), (0.5, 4)] {
        let act = Actuator {
            lag_s,
            delay_cycles,
        };
        let a = run_with(paper, Direction::Forward, 1.0, 14.0, act, 0.05);
        let b = run_with(stiff, Direction::Forward, 1.0, 14.0, act, 0.05);
        print(
            &format!("lag {lag_s} s + {delay_cycles} cycles, 2.2/4.0"),
            &a,
        );
        print(&format!("lag {lag_s} s + {delay_cycles} cycles, 20/60"), &b);
        rows.push((a, b));
    }
    let (a, b) = &rows[2];
    assert!(a.final_y < 0.05 && a.omega_sign_changes <= 4);
    assert!(b.omega_sign_changes >= 8, "{b:?}");
    let (a, b) = &rows[3];
    assert!(a.final_y < 0.05, "{a:?}");
    assert!(b.final_y > 0.05, "{b:?}");
}

/// Figure 9: the path grazes an obstacle; the dynamic corridor makes the robot leave the path
/// just enough, and no point of its outline ever enters the obstacle.
#[test]
fn dynamic_corridor_leaves_the_path_to_clear_an_obstacle() {
    // Obstacle box x ∈ [5, 6] on one side, its edge `edge` metres from the path: less free
    // space than the half width (0.40 m), so the robot must leave its path.
    for (side, edge) in [(-1.0, 0.35), (1.0, 0.35), (-1.0, 0.2), (1.0, 0.1)] {
        let (y_away, clearance) = pass_obstacle(side, edge);
        println!(
            "dynamic corridor, obstacle {} at {edge} m: left the path by {y_away:.3} m, \
             clearance {clearance:.3} m",
            if side < 0.0 { "right" } else { "left" }
        );
        // it had to move at least 0.40 − edge off the path
        assert!(y_away >= 0.4 - edge, "{y_away}");
        assert!(clearance >= 0.0);
    }
}

/// Drives past the obstacle; returns how far the robot left the path (away from the obstacle)
/// and the smallest clearance between its outline and the obstacle.
fn pass_obstacle(side: f64, edge: f64) -> (f64, f64) {
    let inside = |x: f64, y: f64| {
        let y = y * side; // y > 0 towards the obstacle
        (5.0..=6.0).contains(&x) && (edge..=HALF_WIDTH).contains(&y)
    };
    let space = move |from: (f64, f64), dir: (f64, f64), max_m: f64| -> f64 {
        let mut d = 0.0;
        while d < max_m {
            let (x, y) = (from.0 + d * dir.0, from.1 + d * dir.1);
            if y.abs() >= HALF_WIDTH || inside(x, y) {
                return d;
            }
            d += 0.005;
        }
        max_m
    };
    let params = ClmpcParams::default();
    let fp = Footprint::new(params.front_m, params.rear_m, params.width_m);
    let mut mpc = Clmpc::new(params).unwrap();
    let path = ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)]).unwrap();
    let mut pose = Pose::default();
    let mut v = 1.0;
    let mut y_away: f64 = 0.0;
    let mut clearance = f64::INFINITY;
    for i in 0..280 {
        let out = mpc.step(&ClmpcInput {
            pose,
            speed_mps: v,
            path: Some(&path),
            direction: Direction::Forward,
            dt_s: DT,
            corridor: Corridor::FreeSpace(&space),
            cost_ahead: 0,
        });
        assert_eq!(
            out.status,
            Status::Solved,
            "side {side} edge {edge} cycle {i}"
        );
        y_away = y_away.max(-side * pose.y_m);
        // sample the outline every centimetre
        let (s, c) = pose.yaw_rad.sin_cos();
        let (l, w) = (fp.front_m + fp.rear_m, fp.width_m);
        for k in 0..=((2.0 * (l + w)) / 0.01) as usize {
            let t = k as f64 * 0.01;
            let (lon, lat) = if t < l {
                (fp.front_m - t, 0.5 * w)
            } else if t < l + w {
                (-fp.rear_m, 0.5 * w - (t - l))
            } else if t < 2.0 * l + w {
                (-fp.rear_m + (t - l - w), -0.5 * w)
            } else {
                (fp.front_m, -0.5 * w + (t - 2.0 * l - w))
            };
            let (x, y) = (pose.x_m + lon * c - lat * s, pose.y_m + lon * s + lat * c);
            assert!(
                !inside(x, y),
                "cycle {i}: outline point ({x:.3}, {y:.3}) in the obstacle"
            );
            if (5.0..=6.0).contains(&x) {
                clearance = clearance.min(edge - side * y);
            }
        }
        pose = integrate(pose, out.command.v_mps, out.command.omega_radps, DT);
        v = out.command.v_mps;
    }
    assert!(
        pose.y_m.abs() < 0.05,
        "did not come back to the path: {}",
        pose.y_m
    );
    assert!(pose.x_m > 8.0);
    (y_away, clearance)
}

#[test]
fn reverse_converges() {
    let r = run(ClmpcParams::default(), Direction::Reverse, 1.0, 14.0);
    print("reverse", &r);
    assert_eq!(r.not_solved, 0);
    assert!(r.final_y < 0.05);
    assert!(r.overshoot_m < 0.03, "overshoot {}", r.overshoot_m);
    // the yaw-rate limit (1 rad/s) is reached and holds
    assert!(
        r.omega_peak <= 1.0 + 1e-9 && r.omega_peak > 0.95,
        "{}",
        r.omega_peak
    );
}
