//! Scenario files: a corridor, obstacles, the forklift, its sensors, a start and a goal.
//!
//! ```yaml
//! name: right_obstacle          # optional; defaults to the file's stem
//! robot: { front: 0.45, rear: 0.92, width: 0.80, mass: 120, inertia: 25,
//!          max_speed: 1.0, max_accel: 0.5, max_yaw_rate: 1.0, loaded: false }   # optional
//! corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
//! # or, instead of corridor, start and goal: a route on a road map (relative to this file);
//! # the world is every corridor of the map (walls where no corridor continues), the start the
//! # first node facing the first leg (or `start`, if given), the goal the last node:
//! # map: { file: ../../maps/factory.geojson, from: j_store, to: h_press1 }
//! walls: true                   # optional: real walls along both edges
//! start: [0.5, 0.0, 0.0]        # x, y, yaw (rad) of the control point
//! goal: [19.0, 0.0]             # x, y
//! speed: 1.0                    # cruise speed, m/s
//! obstacles:
//!   - box: [8.0, -0.9, 0.6, 0.6]            # centre x, y, size x, size y (m)
//!     yaw: 0.0                              # optional, rad
//!   - box: [12.0, 1.2, 0.5, 0.5]
//!     moves: [[0, 12, 1.2], [4, 12, 0.4]]   # [t, x, y]: the centre, linear between
//! lidar: { range: 20, fov_deg: 270, beams: 1081, rate_hz: 20, noise_std: 0.01, seed: 7 }
//! localization: { noise_std_m: 0.01, noise_std_rad: 0.0035, seed: 11 }   # optional
//! odometry: { noise_std: 0.01, scale_error: 0.0005, seed: 13 }           # optional
//! time_limit_s: 60
//! expect: success               # optional; `failure`: must end stopped, safely, short of the goal
//! emergency_stop: { at_s: 6, release_s: 8, reset_s: [7, 12] }   # optional: pressed, released,
//!                               # the reset button pressed (held 0.2 s each); no release: never
//! ```
//!
//! Every key of `robot`, `lidar`, `localization` and `odometry` is optional; the defaults are the
//! ones of [`RobotParams::default`], [`LidarParams::default`], [`LocalizationNoise::default`] and
//! [`OdometryNoise::default`]. Beside those of the example, `robot` also takes `max_yaw_accel`
//! (rad/s², default 2.0), `lag_s` (actuator time constant, default 0.1) and `track` (wheel
//! separation for odometry, default 0.60); `lidar` takes `mount: [x, y, yaw]` (default
//! `[0.40, 0, 0]`) and `range_min` (default 0.05).
//!
//! With `loaded: true` the footprint grows to take the load on the forks: `rear` defaults to
//! [`forklift::Footprint::LOADED`]'s (explicit values win). The load's mass is
//! not added: set `mass` and `inertia` for it.
//!
//! A moving box's position is given by its `moves` alone (the centre in `box` is not used); before
//! the first waypoint and after the last it holds still there.
//!
//! Refused before a run, each at its `file:line:column`, all at once: unknown keys, wrong types,
//! fewer than two corridor points (or more than [`msgs::MAX_CORRIDOR_POINTS`]), repeated points,
//! a bend sharper than 120°, a non-positive width, speed, time limit, robot dimension or limit,
//! start or goal outside the corridor, an obstacle of zero or negative size, `moves` times that do
//! not increase, more lidar beams than [`msgs::MAX_BEAMS`].

use std::path::Path;

use config::{Diagnostics, Source};
use msgs::{Header, Point2, Pose2};
use serde::Deserialize;

use crate::corridor::CorridorGeometry;
use crate::geom::Rect;

mod check;

use check::{Checker, RawScenario};

pub use crate::params::{LidarParams, LocalizationNoise, OdometryNoise, RobotParams};

/// How a scenario is meant to end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Expect {
    /// At the goal, stopped, before the time limit.
    #[default]
    Success,
    /// Stopped, safely (no collision), short of the goal: the way is closed.
    Failure,
}

/// A point the centre of a moving box passes at a given time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Time, s of sim time.
    pub t_s: f64,
    /// Position of the box's centre.
    pub at: Point2,
}

/// How an obstacle moves.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// It stays at this centre.
    Static(Point2),
    /// Its centre moves linearly between timed waypoints (times increasing), holding the first
    /// position before the first and the last after the last.
    Waypoints(Vec<Waypoint>),
}

/// A box: a static or moving rectangular obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Size along the box's own x axis, m.
    pub size_x_m: f64,
    /// Size along its y axis, m.
    pub size_y_m: f64,
    /// Heading of its x axis, rad.
    pub yaw_rad: f64,
    /// Where it is.
    pub motion: Motion,
}

impl Obstacle {
    /// The centre at time `t_s`.
    pub fn centre_at(&self, t_s: f64) -> Point2 {
        match &self.motion {
            Motion::Static(c) => *c,
            Motion::Waypoints(w) => {
                let (Some(first), Some(last)) = (w.first(), w.last()) else {
                    return Point2::default();
                };
                if t_s <= first.t_s {
                    return first.at;
                }
                if t_s >= last.t_s {
                    return last.at;
                }
                let i = w.partition_point(|p| p.t_s <= t_s).clamp(1, w.len() - 1);
                let (a, b) = (w[i - 1], w[i]);
                let f = (t_s - a.t_s) / (b.t_s - a.t_s);
                Point2::new(
                    a.at.x + f * (b.at.x - a.at.x),
                    a.at.y + f * (b.at.y - a.at.y),
                )
            }
        }
    }

    /// The rectangle it covers at time `t_s`.
    pub fn rect_at(&self, t_s: f64) -> Rect {
        Rect::new(
            self.centre_at(t_s),
            self.size_x_m,
            self.size_y_m,
            self.yaw_rad,
        )
    }

    /// Whether it moves.
    pub fn is_dynamic(&self) -> bool {
        matches!(self.motion, Motion::Waypoints(_))
    }
}

/// When the truck's emergency stop is pressed, released and its reset button pressed, in a
/// scenario (`emergency_stop:`). The simulated drive halts while the stop is engaged and reports
/// the circuit to the stack every tick (`msgs::EmergencyStop`); each reset press is held for
/// [`RESET_PRESS_S`].
#[derive(Debug, Clone, PartialEq)]
pub struct EmergencyStopScript {
    /// Pressed at, s of sim time.
    pub at_s: f64,
    /// Released at, s (never, if absent).
    pub release_s: Option<f64>,
    /// The reset button pressed at these times, s (any time: a press while engaged must do
    /// nothing).
    pub reset_s: Vec<f64>,
}

/// How long a scripted press of the reset button lasts, s.
pub const RESET_PRESS_S: f64 = 0.2;

impl EmergencyStopScript {
    /// The circuit at `t_s`: (engaged, reset button pressed).
    pub fn at(&self, t_s: f64) -> (bool, bool) {
        let engaged = t_s >= self.at_s && self.release_s.is_none_or(|r| t_s < r);
        let reset = self
            .reset_s
            .iter()
            .any(|&r| t_s >= r && t_s < r + RESET_PRESS_S);
        (engaged, reset)
    }
}

/// A scenario's route on a road map.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioRoute {
    /// The map file (resolved against the scenario's directory).
    pub map: std::path::PathBuf,
    /// The start node, by name or id.
    pub from: String,
    /// The goal node, by name or id.
    pub to: String,
    /// A bin to take on the way at this pick station (then `drop` it), by name or id.
    pub pick: Option<String>,
    /// … and the drop station to set it down at.
    pub drop: Option<String>,
}

/// The corridor as written in the scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct CorridorSpec {
    /// Centre line, at least two points.
    pub points: Vec<Point2>,
    /// Full width, m (the narrowest section's, for a route).
    pub width_m: f64,
    /// For a route on a road map: every corridor of the map, each a centre line and its width
    /// (empty for a corridor written in the scenario). The world is then the whole network.
    pub sections: Vec<(Vec<Point2>, f64)>,
}

impl CorridorSpec {
    /// The corridor's geometry (walls, band).
    pub fn geometry(&self) -> CorridorGeometry {
        if self.sections.is_empty() {
            CorridorGeometry::new(&self.points, self.width_m)
        } else {
            CorridorGeometry::from_network(&self.points, &self.sections)
        }
    }

    /// The corridor as a message.
    pub fn to_msg(&self) -> msgs::Corridor {
        let mut centre = msgs::FixedVec::new();
        // The scenario check keeps the points within the message's capacity.
        let n = self.points.len().min(msgs::MAX_CORRIDOR_POINTS);
        let _ = centre.extend_from_slice(&self.points[..n]);
        msgs::Corridor {
            centre,
            width_m: self.width_m,
        }
    }
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name (the file's stem unless given).
    pub name: String,
    /// The forklift.
    pub robot: RobotParams,
    /// The corridor.
    pub corridor: CorridorSpec,
    /// Whether real walls stand along the corridor's edges (seen by the lidar, collided with).
    pub walls: bool,
    /// Start pose of the control point.
    pub start: Pose2,
    /// Where the control point must stop.
    pub goal: Point2,
    /// Cruise speed, m/s.
    pub speed_mps: f64,
    /// Boxes.
    pub obstacles: Vec<Obstacle>,
    /// The lidar.
    pub lidar: LidarParams,
    /// Localization noise.
    pub localization: LocalizationNoise,
    /// Wheel odometry noise.
    pub odometry: OdometryNoise,
    /// Time limit, s of sim time.
    pub time_limit_s: f64,
    /// How the run is meant to end.
    pub expect: Expect,
    /// The emergency stop pressed, released and reset during the run, if it is.
    pub emergency_stop: Option<EmergencyStopScript>,
    /// The route on a road map the scenario was made from (`map:`), if it was: the graph's
    /// `route` nodes take it when the scenario is run.
    pub route: Option<ScenarioRoute>,
    /// The map's stations (for a route scenario; none otherwise): where the forks can take and
    /// set down bins.
    pub stations: Vec<roadmap::Station>,
    /// Bins to deliver for success (1 when the route has a `pick` and a `drop`).
    pub deliveries: u32,
}

impl Scenario {
    /// Reads and checks a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, Diagnostics> {
        let src = Source::read(path.as_ref())?;
        Self::from_source(src)
    }

    /// Checks a scenario held in memory (its name defaults to the stem of the source's name).
    pub fn from_source(src: Source) -> Result<Scenario, Diagnostics> {
        let raw: RawScenario = src.parse()?;
        Checker {
            src: &src,
            errors: Vec::new(),
        }
        .check(raw)
    }

    /// The mission this scenario gives the stack: its corridor, goal and cruise speed, forward,
    /// loaded or not.
    pub fn mission(&self, header: Header) -> msgs::Mission {
        msgs::Mission {
            header,
            id: 0,
            corridor: self.corridor.to_msg(),
            goal: self.goal,
            cruise_mps: self.speed_mps,
            direction: msgs::Direction::Forward,
            loaded: self.robot.loaded,
            goal_tolerance_m: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_box_interpolates_and_holds() {
        let o = Obstacle {
            size_x_m: 0.5,
            size_y_m: 0.5,
            yaw_rad: 0.0,
            motion: Motion::Waypoints(vec![
                Waypoint {
                    t_s: 0.0,
                    at: Point2::new(12.0, 1.2),
                },
                Waypoint {
                    t_s: 4.0,
                    at: Point2::new(12.0, 0.4),
                },
                Waypoint {
                    t_s: 10.0,
                    at: Point2::new(12.0, 0.4),
                },
                Waypoint {
                    t_s: 12.0,
                    at: Point2::new(14.0, 1.2),
                },
            ]),
        };
        assert_eq!(o.centre_at(-1.0), Point2::new(12.0, 1.2));
        assert!(o.centre_at(1.0).dist(Point2::new(12.0, 1.0)) < 1e-12);
        assert!(o.centre_at(4.0).dist(Point2::new(12.0, 0.4)) < 1e-12);
        assert!(o.centre_at(7.0).dist(Point2::new(12.0, 0.4)) < 1e-12);
        assert!(o.centre_at(11.0).dist(Point2::new(13.0, 0.8)) < 1e-12);
        assert_eq!(o.centre_at(30.0), Point2::new(14.0, 1.2));
    }

    #[test]
    fn increment_spans_the_field_of_view() {
        let l = LidarParams::default();
        assert!((l.angle_increment_rad() - 0.25f64.to_radians()).abs() < 1e-12);
        assert!((l.angle_min_rad() + 135f64.to_radians()).abs() < 1e-12);
        let full = LidarParams {
            fov_deg: 360.0,
            beams: 720,
            ..l
        };
        assert!((full.angle_increment_rad() - 0.5f64.to_radians()).abs() < 1e-12);
    }
}
