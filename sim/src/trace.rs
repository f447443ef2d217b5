//! The run's trace, for pictures and spreadsheets: true pose, speed and FSM state at a fixed
//! interval, and the planner paths the caller pushed.

use std::fmt::Write;

use msgs::{NavState, Point2, Pose2};

/// One sample of the trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Sim time, s.
    pub t_s: f64,
    /// True pose of the control point (heading wrapped to (−π, π]).
    pub pose: Pose2,
    /// True forward speed, m/s.
    pub v_mps: f64,
    /// True yaw rate, rad/s.
    pub omega_rps: f64,
    /// The FSM state the caller last reported.
    pub state: NavState,
    /// The odometry's pose (odometry frame), to see its drift.
    pub odom: Pose2,
    /// Distance from the control point to the corridor's centre line, m.
    pub lateral_error_m: f64,
    /// Distance from the footprint to the nearest obstacle or wall, m (infinite if none).
    pub clearance_m: f64,
}

/// A planner path, as pushed by the caller.
#[derive(Debug, Clone, PartialEq)]
pub struct TracePath {
    /// Sim time it was pushed at, s.
    pub t_s: f64,
    /// Its points, in the map frame.
    pub points: Vec<Point2>,
}

/// Samples and paths of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Time between samples, s (0: every step).
    pub interval_s: f64,
    /// The samples, in time order.
    pub samples: Vec<TraceSample>,
    /// The planner paths, in time order.
    pub paths: Vec<TracePath>,
}

impl Trace {
    /// An empty trace sampled every `interval_s`.
    pub fn new(interval_s: f64) -> Self {
        Self {
            interval_s,
            samples: Vec::new(),
            paths: Vec::new(),
        }
    }

    /// Records a planner path at `t_s` (an empty path, or one equal to the last, is skipped).
    pub fn push_path(&mut self, t_s: f64, points: &[Point2]) {
        if points.is_empty() || self.paths.last().is_some_and(|p| p.points == points) {
            return;
        }
        self.paths.push(TracePath {
            t_s,
            points: points.to_vec(),
        });
    }
}

/// The samples as CSV with a header line:
/// `t_s,x_m,y_m,yaw_rad,v_mps,omega_rps,state,odom_x_m,odom_y_m,odom_yaw_rad,lateral_error_m,clearance_m`.
pub fn write_csv(trace: &Trace) -> String {
    let mut out = String::with_capacity(96 * (trace.samples.len() + 1));
    out.push_str("t_s,x_m,y_m,yaw_rad,v_mps,omega_rps,state,odom_x_m,odom_y_m,odom_yaw_rad,lateral_error_m,clearance_m\n");
    for s in &trace.samples {
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{:.3},{:.4},{:.4},{:.5},{:.4},{:.4},{},{:.4},{:.4},{:.5},{:.4},{}",
            s.t_s,
            s.pose.x,
            s.pose.y,
            s.pose.yaw,
            s.v_mps,
            s.omega_rps,
            s.state.name(),
            s.odom.x,
            s.odom.y,
            s.odom.yaw,
            s.lateral_error_m,
            if s.clearance_m.is_finite() {
                format!("{:.4}", s.clearance_m)
            } else {
                String::new()
            },
        );
    }
    out
}
