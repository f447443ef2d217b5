//! Behaviour of the public API: parameter checks, statuses, the footprint's linearisation.

use clmpc::{
    Clmpc, ClmpcError, ClmpcInput, ClmpcParams, Command, Corridor, Direction, Footprint,
    FootprintCorners, Pose, ReferencePath, Status, StopReason,
};

fn straight() -> ReferencePath {
    ReferencePath::new(&[(0.0, 0.0), (20.0, 0.0)]).unwrap()
}

fn input<'a>(
    path: Option<&'a ReferencePath>,
    pose: Pose,
    corridor: Corridor<'a>,
) -> ClmpcInput<'a> {
    ClmpcInput {
        pose,
        speed_mps: 1.0,
        path,
        direction: Direction::Forward,
        dt_s: 0.05,
        corridor,
        cost_ahead: 0,
    }
}

const WIDE: Corridor<'static> = Corridor::Constant {
    left_m: 1.5,
    right_m: 1.5,
};

fn at(x: f64, y: f64, yaw: f64) -> Pose {
    Pose {
        x_m: x,
        y_m: y,
        yaw_rad: yaw,
    }
}

#[test]
fn bad_params_are_refused() {
    let d = ClmpcParams::default();
    assert!(d.validate().is_ok());
    assert_eq!(d.steps(), 20);
    let bad = |p: ClmpcParams| Clmpc::new(p).err();
    assert!(matches!(
        bad(ClmpcParams { width_m: -0.8, ..d }),
        Some(ClmpcError::InvalidParam {
            name: "width_m",
            ..
        })
    ));
    assert!(matches!(
        bad(ClmpcParams { step_m: 0.3, ..d }),
        Some(ClmpcError::HorizonSteps { .. })
    ));
    assert!(matches!(
        bad(ClmpcParams {
            horizon_m: f64::NAN,
            ..d
        }),
        Some(ClmpcError::InvalidParam {
            name: "horizon_m",
            ..
        })
    ));
    assert!(matches!(
        bad(ClmpcParams { lambda: 0.0, ..d }),
        Some(ClmpcError::InvalidParam { name: "lambda", .. })
    ));
    assert!(matches!(
        bad(ClmpcParams { rear_m: -0.1, ..d }),
        Some(ClmpcError::InvalidParam { name: "rear_m", .. })
    ));
    assert!(matches!(
        bad(ClmpcParams {
            max_yaw_rate_radps: 0.0,
            ..d
        }),
        Some(ClmpcError::InvalidParam {
            name: "max_yaw_rate_radps",
            ..
        })
    ));
    assert!(matches!(
        bad(ClmpcParams {
            slow_speed_mps: 2.0,
            ..d
        }),
        Some(ClmpcError::InvalidParam {
            name: "slow_speed_mps",
            ..
        })
    ));
    assert!(matches!(
        bad(ClmpcParams {
            horizon_m: 100.0,
            ..d
        }),
        Some(ClmpcError::HorizonSteps { .. })
    ));
    // 0 % enlargement does not cover the model's drift over 2 m at 0.30 rad; 4 % does.
    let e = bad(ClmpcParams { enlarge: 0.0, ..d });
    assert!(
        matches!(e, Some(ClmpcError::NotConservative { .. })),
        "{e:?}"
    );
    println!("{}", e.unwrap());
    // a longer horizon needs a smaller θ_max (or a larger enlargement)
    assert!(matches!(
        bad(ClmpcParams {
            horizon_m: 3.0,
            ..d
        }),
        Some(ClmpcError::NotConservative { .. })
    ));
    assert!(
        Clmpc::new(ClmpcParams {
            horizon_m: 3.0,
            theta_max_rad: 0.25,
            ..d
        })
        .is_ok()
    );
    assert!(
        Clmpc::new(ClmpcParams {
            horizon_m: 4.0,
            step_m: 0.2,
            theta_max_rad: 0.2,
            ..d
        })
        .is_ok()
    );
    // set_params refuses too, and keeps the old set
    let mut mpc = Clmpc::new(d).unwrap();
    assert!(mpc.set_params(ClmpcParams { k_p: -1.0, ..d }).is_err());
    assert_eq!(mpc.params().k_p, 2.2);
}

#[test]
fn linearised_corners_never_under_estimate_up_to_theta_max() {
    let fp = Footprint::new(0.45, 0.92, 0.80);
    let table: Vec<(f64, f64, f64)> = [0.0, 0.04]
        .iter()
        .flat_map(|&e| [0.0, 1.0, 2.0].map(|s| (e, s, fp.conservative_theta_max(e, s))))
        .collect();
    for (e, s, t) in &table {
        println!(
            "enlarge {:>2.0} %, drift {s} m: conservative up to |θ| = {t:.3} rad",
            e * 100.0
        );
    }
    let geo = fp.conservative_theta_max(0.04, 0.0);
    let over_horizon = fp.conservative_theta_max(0.04, 2.0);
    // The bound by hand. With k = 1 + enlarge, half width w, arms ℓ_f, ℓ_r, a state reached by
    // holding θ > 0 over a drift s (the linear model puts it at s·θ, the robot at s·tan θ), the
    // left corners' margins (linear minus exact; the right corners and θ < 0 mirror them) are
    //   lead:  w(k − cos θ) + ℓ_f(kθ − sin θ) + s(θ − tan θ)
    //   trail: w(k − cos θ) − ℓ_r(kθ − sin θ) + s(θ − tan θ)
    // and θ_max is the first θ where one of them, at s = 0 or s = drift, goes negative (found
    // here by bisection on the formula, not by the library's sweep of its corner functions).
    let by_hand = |enlarge: f64, drift: f64| {
        let (k, w, lf, lr) = (1.0 + enlarge, 0.40, 0.45, 0.92);
        let margin = |t: f64| {
            [0.0, drift]
                .iter()
                .flat_map(|&s| {
                    let common = w * (k - t.cos()) + s * (t - t.tan());
                    [
                        common + lf * (k * t - t.sin()),
                        common - lr * (k * t - t.sin()),
                    ]
                })
                .fold(f64::INFINITY, f64::min)
        };
        // The margin is ≥ 0 from θ = 0 up to the root: the first sign change on a fine scan,
        // then bisection.
        let mut lo = 0.0;
        let mut hi = lo;
        while hi < std::f64::consts::FRAC_PI_2 && margin(hi + 1e-3) >= 0.0 {
            hi += 1e-3;
        }
        lo = lo.max(hi);
        hi = (hi + 1e-3).min(std::f64::consts::FRAC_PI_2);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if margin(mid) >= 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    // The library sweeps in 5·10⁻⁴ rad steps: it finds the root to within a step below.
    for (e, s, lib) in [(0.04, 0.0, geo), (0.04, 2.0, over_horizon)]
        .into_iter()
        .chain([(0.0, 2.0, fp.conservative_theta_max(0.0, 2.0))])
    {
        let want = by_hand(e, s);
        assert!(
            lib <= want + 1e-9 && lib > want - 5e-4 - 1e-9,
            "enlarge {e}, drift {s}: library {lib:.5} rad, by hand {want:.5} rad"
        );
    }
    // Enlarging the corners by 4 % widens the bound over the horizon (it is why they are).
    assert!(over_horizon > fp.conservative_theta_max(0.0, 2.0) + 0.05);
    // Sweep independently of the library's own sweep, both directions.
    for direction in [Direction::Forward, Direction::Reverse] {
        let arms = fp.arms(direction, 0.04);
        for i in -1000..=1000 {
            let th = geo * i as f64 / 1000.0;
            for y in [-0.3, 0.0, 0.7] {
                let lin = arms.linear_corners(y, th);
                let ex = fp.exact_corners(direction, y, th);
                assert!(lin.lead_left_m >= ex.lead_left_m - 1e-12, "θ {th}");
                assert!(lin.trail_left_m >= ex.trail_left_m - 1e-12, "θ {th}");
                assert!(lin.lead_right_m <= ex.lead_right_m + 1e-12, "θ {th}");
                assert!(lin.trail_right_m <= ex.trail_right_m + 1e-12, "θ {th}");
            }
        }
        // ... and the bound is tight: a little further the inward-swinging rear corner is
        // under-estimated.
        let th = geo + 0.01;
        let lin = arms.linear_corners(0.0, -th);
        let ex = fp.exact_corners(direction, 0.0, -th);
        let worst = (lin.lead_left_m - ex.lead_left_m)
            .min(lin.trail_left_m - ex.trail_left_m)
            .min(ex.lead_right_m - lin.lead_right_m)
            .min(ex.trail_right_m - lin.trail_right_m);
        let lin = arms.linear_corners(0.0, th);
        let ex = fp.exact_corners(direction, 0.0, th);
        let worst = worst
            .min(lin.lead_left_m - ex.lead_left_m)
            .min(lin.trail_left_m - ex.trail_left_m)
            .min(ex.lead_right_m - lin.lead_right_m)
            .min(ex.trail_right_m - lin.trail_right_m);
        assert!(worst < 0.0, "{direction:?}: still conservative at {th}");
    }
    // Over the horizon: held heading θ for 2 m, the linear model drifts 2θ, the robot 2 tan θ.
    let arms = fp.arms(Direction::Forward, 0.04);
    for i in -300..=300 {
        let th = over_horizon * i as f64 / 300.0;
        let lin = arms.linear_corners(2.0 * th, th);
        let ex = fp.exact_corners(Direction::Forward, 2.0 * th.tan(), th);
        assert!(lin.max_left_m() >= ex.max_left_m() - 1e-12, "θ {th}");
        assert!(lin.min_right_m() <= ex.min_right_m() + 1e-12, "θ {th}");
    }
}

#[test]
fn corridor_narrower_than_the_robot_is_a_safety_stop() {
    let path = straight();
    let mut mpc = Clmpc::new(ClmpcParams::default()).unwrap();
    // 0.78 m of free space for a 0.80 m forklift (0.832 m enlarged).
    let tight = Corridor::Constant {
        left_m: 0.39,
        right_m: 0.39,
    };
    let out = mpc.step(&input(Some(&path), at(1.0, 0.0, 0.0), tight));
    match out.status {
        Status::SafetyStop(StopReason::TooNarrow {
            step,
            free_m,
            needed_m,
        }) => {
            assert_eq!(step, 1);
            assert!((free_m - 0.78).abs() < 1e-12);
            assert!((needed_m - 0.832).abs() < 1e-12);
        }
        s => panic!("{s:?}"),
    }
    assert_eq!(out.command, Command::default());
    assert_eq!(out.horizon.len(), 20);

    // Dynamic corridor: free space 3 m wide, but 1.2 m ahead a 0.7 m gap. The stop is
    // predictive: the robot is still in the open.
    let gap = |from: (f64, f64), dir: (f64, f64), max_m: f64| -> f64 {
        let mut d = 0.0;
        while d < max_m {
            let (x, y) = (from.0 + d * dir.0, from.1 + d * dir.1);
            if y.abs() >= 1.5 || ((3.2..3.5).contains(&x) && y.abs() >= 0.35) {
                return d;
            }
            d += 0.01;
        }
        max_m
    };
    let out = mpc.step(&input(
        Some(&path),
        at(1.0, 0.0, 0.0),
        Corridor::FreeSpace(&gap),
    ));
    match out.status {
        Status::SafetyStop(StopReason::TooNarrow { step, free_m, .. }) => {
            // the front (0.468 m enlarged) reaches x = 3.2 at s = 2.73: step 18 of 20
            assert!((17..=19).contains(&step), "step {step}");
            assert!((free_m - 0.70).abs() < 0.03, "free {free_m}");
        }
        s => panic!("{s:?}"),
    }
    assert_eq!(out.command.v_mps, 0.0);
    // farther away it is not seen yet
    let out = mpc.step(&input(
        Some(&path),
        at(0.0, 0.0, 0.0),
        Corridor::FreeSpace(&gap),
    ));
    assert_eq!(out.status, Status::Solved);
}

#[test]
fn no_path_end_of_path_and_bad_inputs_stop() {
    let path = straight();
    let mut mpc = Clmpc::new(ClmpcParams::default()).unwrap();
    let out = mpc.step(&input(None, at(0.0, 0.0, 0.0), WIDE));
    assert_eq!(out.status, Status::NoPath);
    assert_eq!(out.command, Command::default());
    let out = mpc.step(&input(Some(&path), at(20.5, 0.1, 0.0), WIDE));
    assert_eq!(out.status, Status::EndOfPath);
    assert_eq!(out.command, Command::default());
    assert!((out.error.unwrap().s_m - 20.5).abs() < 1e-12);
    let out = mpc.step(&input(Some(&path), at(f64::NAN, 0.0, 0.0), WIDE));
    assert_eq!(
        out.status,
        Status::SafetyStop(StopReason::InvalidInput("pose"))
    );
    let out = mpc.step(&ClmpcInput {
        dt_s: -0.1,
        ..input(Some(&path), at(1.0, 0.0, 0.0), WIDE)
    });
    assert_eq!(
        out.status,
        Status::SafetyStop(StopReason::InvalidInput("dt_s"))
    );
    // A free-space probe that answers NaN counts as blocked.
    let nan = |_: (f64, f64), _: (f64, f64), _: f64| f64::NAN;
    let out = mpc.step(&input(
        Some(&path),
        at(1.0, 0.0, 0.0),
        Corridor::FreeSpace(&nan),
    ));
    assert!(matches!(
        out.status,
        Status::SafetyStop(StopReason::TooNarrow { step: 1, .. })
    ));
}

#[test]
fn a_constant_curvature_arc_is_tracked_without_offset() {
    // Radius 5 m arc, sampled every 5 cm; the robot starts on it, aligned, at 1 m/s. The
    // control weight is on u − c, so following the arc costs nothing and nothing pulls the
    // robot off it.
    let r = 5.0;
    let pts: Vec<_> = (0..=400)
        .map(|i| {
            let a = i as f64 * 0.05 / r;
            (r * a.sin(), r * (1.0 - a.cos()))
        })
        .collect();
    let path = ReferencePath::new(&pts).unwrap();
    let p = ClmpcParams {
        max_lat_accel_mps2: 1.0,
        ..ClmpcParams::default()
    };
    let mut mpc = Clmpc::new(p).unwrap();
    let mut pose = at(0.0, 0.0, 0.0);
    let mut v = 0.0;
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let out = mpc.step(&ClmpcInput {
            speed_mps: v,
            ..input(Some(&path), pose, WIDE)
        });
        assert_eq!(out.status, Status::Solved);
        let e = out.error.unwrap();
        worst = worst.max(e.lateral_m.abs());
        let (vv, w) = (out.command.v_mps, out.command.omega_radps);
        // exact unicycle
        let yaw1 = pose.yaw_rad + w * 0.05;
        pose = if w.abs() < 1e-12 {
            at(
                pose.x_m + vv * 0.05 * pose.yaw_rad.cos(),
                pose.y_m + vv * 0.05 * pose.yaw_rad.sin(),
                yaw1,
            )
        } else {
            at(
                pose.x_m + vv / w * (yaw1.sin() - pose.yaw_rad.sin()),
                pose.y_m - vv / w * (yaw1.cos() - pose.yaw_rad.cos()),
                yaw1,
            )
        };
        v = vv;
    }
    println!("arc r = 5 m: worst |y| = {worst:.4} m, final speed {v:.3} m/s");
    // sqrt(a_lat / c) = sqrt(1 / 0.2) > cruise
    assert!((v - 1.0).abs() < 1e-9);
    // (A weight on u² instead of (u − c)² leaves 4.6 mm here.)
    assert!(worst < 0.001, "worst lateral error {worst}");
}

#[test]
fn stops_at_the_end_of_the_path() {
    let path = ReferencePath::new(&[(0.0, 0.0), (4.0, 0.0)]).unwrap();
    let mut mpc = Clmpc::new(ClmpcParams::default()).unwrap();
    let mut pose = at(0.0, 0.0, 0.0);
    let mut v = 1.0;
    let mut ended = false;
    for _ in 0..400 {
        let out = mpc.step(&ClmpcInput {
            speed_mps: v,
            ..input(Some(&path), pose, WIDE)
        });
        if out.status == Status::EndOfPath {
            ended = true;
            break;
        }
        assert_eq!(out.status, Status::Solved);
        let dv = (out.command.v_mps - v).abs();
        assert!(dv <= 0.5 * 0.05 + 1e-12, "acceleration {}", dv / 0.05);
        v = out.command.v_mps;
        pose.x_m += v * 0.05;
    }
    assert!(ended);
    println!("stopped at x = {:.4} m, v = {v:.3} m/s", pose.x_m);
    assert!(
        pose.x_m >= 4.0 - 0.02 && pose.x_m <= 4.0 + 0.01,
        "x {}",
        pose.x_m
    );
    assert!(v <= 0.15, "arrived at {v} m/s");
}
