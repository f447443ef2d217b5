//! What the tracker's benchmarks share: the parameters at n steps over the 2 m horizon, the
//! lateral-offset input against the wall, and the closed-loop manoeuvre's poses.

use clmpc::{Clmpc, ClmpcInput, ClmpcParams, Corridor, Direction, Pose, ReferencePath};

pub fn params(n: usize) -> ClmpcParams {
    let step_m = 2.0 / n as f64;
    ClmpcParams {
        step_m,
        probe_spacing_m: 0.05,
        ..ClmpcParams::default()
    }
}

pub fn input<'a>(path: &'a ReferencePath, corridor: Corridor<'a>) -> ClmpcInput<'a> {
    ClmpcInput {
        pose: Pose {
            x_m: 3.0,
            y_m: 0.8,
            yaw_rad: -0.1,
        },
        speed_mps: 1.0,
        path: Some(path),
        direction: Direction::Forward,
        dt_s: 0.05,
        corridor,
        cost_ahead: 0,
    }
}

pub const CORRIDOR: Corridor<'static> = Corridor::Constant {
    left_m: 1.5,
    right_m: 1.5,
};

/// The poses of the closed-loop lateral-offset run (default controller, exact unicycle).
pub fn manoeuvre(path: &ReferencePath) -> Vec<Pose> {
    let mut mpc = Clmpc::new(ClmpcParams::default()).unwrap();
    let mut pose = Pose {
        x_m: 0.0,
        y_m: 1.0,
        yaw_rad: 0.0,
    };
    let mut poses = Vec::new();
    for _ in 0..240 {
        poses.push(pose);
        let out = mpc.step(&ClmpcInput {
            pose,
            ..input(path, CORRIDOR)
        });
        let (v, w) = (out.command.v_mps, out.command.omega_radps);
        let yaw1 = pose.yaw_rad + w * 0.05;
        pose = if w.abs() < 1e-12 {
            Pose {
                x_m: pose.x_m + v * 0.05 * pose.yaw_rad.cos(),
                y_m: pose.y_m + v * 0.05 * pose.yaw_rad.sin(),
                yaw_rad: yaw1,
            }
        } else {
            Pose {
                x_m: pose.x_m + v / w * (yaw1.sin() - pose.yaw_rad.sin()),
                y_m: pose.y_m - v / w * (yaw1.cos() - pose.yaw_rad.cos()),
                yaw_rad: yaw1,
            }
        };
    }
    poses
}
