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
    /// Samples kept at most: past this, every other one is dropped and the interval doubles, so
    /// a run of any length (a soak of hours) keeps a bounded trace of its whole span.
    pub const MAX_SAMPLES: usize = 20_000;
    /// Paths kept at most: past this, every other one is dropped.
    pub const MAX_PATHS: usize = 2_000;

    /// An empty trace sampled every `interval_s`.
    pub fn new(interval_s: f64) -> Self {
        Self {
            interval_s,
            samples: Vec::new(),
            paths: Vec::new(),
        }
    }

    /// Records a sample (the caller paces them every `interval_s`).
    pub fn push_sample(&mut self, s: TraceSample) {
        if self.samples.len() >= Self::MAX_SAMPLES {
            keep_every_other(&mut self.samples);
            self.interval_s = if self.interval_s > 0.0 {
                2.0 * self.interval_s
            } else {
                0.05
            };
        }
        self.samples.push(s);
    }

    /// Records a planner path at `t_s` (an empty path, or one equal to the last, is skipped).
    pub fn push_path(&mut self, t_s: f64, points: &[Point2]) {
        if points.is_empty() || self.paths.last().is_some_and(|p| p.points == points) {
            return;
        }
        if self.paths.len() >= Self::MAX_PATHS {
            keep_every_other(&mut self.paths);
        }
        self.paths.push(TracePath {
            t_s,
            points: points.to_vec(),
        });
    }
}

/// Keeps items 0, 2, 4, …
fn keep_every_other<T>(v: &mut Vec<T>) {
    let mut i = 0;
    v.retain(|_| {
        i += 1;
        i % 2 == 1
    });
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

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64) -> TraceSample {
        TraceSample {
            t_s,
            pose: Pose2::new(t_s, 0.0, 0.0),
            v_mps: 1.0,
            omega_rps: 0.0,
            state: NavState::Move,
            odom: Pose2::new(t_s, 0.0, 0.0),
            lateral_error_m: 0.0,
            clearance_m: f64::INFINITY,
        }
    }

    #[test]
    fn a_long_run_keeps_a_bounded_trace_of_its_whole_span() {
        let mut t = Trace::new(0.05);
        let n = 5 * Trace::MAX_SAMPLES;
        for k in 0..n {
            t.push_sample(sample(k as f64 * 0.05));
        }
        assert!(t.samples.len() <= Trace::MAX_SAMPLES);
        assert!(t.samples.len() > Trace::MAX_SAMPLES / 4);
        assert_eq!(t.samples[0].t_s, 0.0);
        assert_eq!(t.samples.last().unwrap().t_s, (n - 1) as f64 * 0.05);
        // Each decimation doubled the interval the world paces its samples by.
        assert!(t.interval_s >= 0.2, "{}", t.interval_s);
        let mut paths = Trace::new(0.05);
        for k in 0..3 * Trace::MAX_PATHS {
            paths.push_path(k as f64, &[Point2::new(k as f64, 0.0)]);
        }
        assert!(paths.paths.len() <= Trace::MAX_PATHS);
        assert_eq!(paths.paths[0].t_s, 0.0);
    }
}
