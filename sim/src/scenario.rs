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
//! [`Footprint::LOADED`]'s (explicit values win). The load's mass is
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

use config::{Diagnostic, Diagnostics, Location, Source, Spanned};
use forklift::Footprint;
use msgs::{Header, Point2, Pose2};
use serde::Deserialize;

use crate::corridor::CorridorGeometry;
use crate::geom::Rect;

/// The forklift: footprint, inertia, actuator limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// From the control point (wheelbase centre) to the front, m. Default 0.45.
    pub front_m: f64,
    /// From the control point to the rear end of the forks, m. Default 0.92 (1.37 m in all).
    pub rear_m: f64,
    /// Width, m. Default 0.80.
    pub width_m: f64,
    /// Mass, kg, for the energy metric. Default 120.
    pub mass_kg: f64,
    /// Moment of inertia about the control point, kg·m², for the energy metric. Default 25.
    pub inertia_kgm2: f64,
    /// Largest forward or reverse speed, m/s. Default 1.0.
    pub max_speed_mps: f64,
    /// Largest longitudinal acceleration, m/s². Default 0.5.
    pub max_accel_mps2: f64,
    /// Largest yaw rate, rad/s. Default 1.0.
    pub max_yaw_rate_rps: f64,
    /// Largest yaw acceleration, rad/s². Default 2.0.
    pub max_yaw_accel_rps2: f64,
    /// Time constant of the first-order actuator lag, s. Default 0.1.
    pub lag_s: f64,
    /// Distance between the drive wheels, m (odometry). Default 0.60.
    pub track_m: f64,
    /// Whether the forks carry a load. Default false.
    pub loaded: bool,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            front_m: Footprint::UNLOADED.front_m,
            rear_m: Footprint::UNLOADED.rear_m,
            width_m: Footprint::UNLOADED.width_m,
            mass_kg: 120.0,
            inertia_kgm2: 25.0,
            max_speed_mps: 1.0,
            max_accel_mps2: 0.5,
            max_yaw_rate_rps: 1.0,
            max_yaw_accel_rps2: 2.0,
            lag_s: 0.1,
            track_m: 0.60,
            loaded: false,
        }
    }
}

impl RobotParams {
    /// The footprint rectangle with the control point at `pose`.
    pub fn footprint(&self, pose: Pose2) -> Rect {
        Rect::footprint(pose, self.front_m, self.rear_m, self.width_m)
    }
}

/// The 2D lidar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarParams {
    /// Longest range, m; beyond it a beam reads `f32::INFINITY`. Default 20.
    pub range_m: f64,
    /// Shortest valid range, m (reported in the scan). Default 0.05.
    pub range_min_m: f64,
    /// Field of view, degrees, centred on the sensor's x axis. Default 270.
    pub fov_deg: f64,
    /// Beams per revolution. Default 1081 (0.25° apart over 270°).
    pub beams: usize,
    /// Scans per second. Default 20.
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian range noise, m. Default 0.01.
    pub noise_std_m: f64,
    /// Seed of the range noise. Default 7.
    pub seed: u64,
    /// Pose of the sensor in the body frame. Default 0.40 m ahead of the control point, facing
    /// forward: the rear quarter (the forks) is outside its 270° view.
    pub mount: Pose2,
}

impl Default for LidarParams {
    fn default() -> Self {
        Self {
            range_m: 20.0,
            range_min_m: 0.05,
            fov_deg: 270.0,
            beams: 1081,
            rate_hz: 20.0,
            noise_std_m: 0.01,
            seed: 7,
            mount: Pose2::new(0.40, 0.0, 0.0),
        }
    }
}

impl LidarParams {
    /// Angle of the first beam in the sensor frame, rad.
    pub fn angle_min_rad(&self) -> f64 {
        -self.fov_deg.to_radians() / 2.0
    }

    /// Angle between consecutive beams, rad: the field of view spans the first to the last beam,
    /// except a full 360° where the last beam stops one increment short of the first.
    pub fn angle_increment_rad(&self) -> f64 {
        let fov = self.fov_deg.to_radians();
        if self.beams < 2 {
            0.0
        } else if self.fov_deg >= 360.0 {
            fov / self.beams as f64
        } else {
            fov / (self.beams - 1) as f64
        }
    }
}

/// Noise of the map-frame pose that localization (SLAM) reports: truth plus white Gaussian noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizationNoise {
    /// Standard deviation of x and y, m. Default 0.01.
    pub std_m: f64,
    /// Standard deviation of the heading, rad. Default 0.0035 (0.2°).
    pub std_rad: f64,
    /// Seed. Default 11.
    pub seed: u64,
}

impl Default for LocalizationNoise {
    fn default() -> Self {
        Self {
            std_m: 0.01,
            std_rad: 0.0035,
            seed: 11,
        }
    }
}

/// Noise of the wheel speeds that odometry integrates (so that it drifts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryNoise {
    /// Standard deviation of each wheel's speed error, relative to its speed, drawn afresh each
    /// step. Default 0.01.
    pub noise_std: f64,
    /// Calibration error of the wheel radii, relative: the left wheel reads `1 + scale_error`
    /// times its speed, the right `1 − scale_error` (a slow drift to the right). Default 0.0005:
    /// about 1–2 % of the distance driven, sideways, over a 20 m corridor.
    pub scale_error: f64,
    /// Seed. Default 13.
    pub seed: u64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        Self {
            noise_std: 0.01,
            scale_error: 0.0005,
            seed: 13,
        }
    }
}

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

// ---------------------------------------------------------------------------------------------
// Raw: what the file says, with positions.

type Num = Spanned<f64>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    robot: Option<RawRobot>,
    #[serde(default)]
    corridor: Option<RawCorridor>,
    #[serde(default)]
    map: Option<Spanned<RawMapRoute>>,
    #[serde(default)]
    walls: Option<bool>,
    #[serde(default)]
    start: Option<Spanned<[f64; 3]>>,
    #[serde(default)]
    goal: Option<Spanned<[f64; 2]>>,
    speed: Num,
    #[serde(default)]
    obstacles: Vec<RawObstacle>,
    #[serde(default)]
    lidar: Option<RawLidar>,
    #[serde(default)]
    localization: Option<RawLocalization>,
    #[serde(default)]
    odometry: Option<RawOdometry>,
    time_limit_s: Num,
    #[serde(default)]
    expect: Option<Expect>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    front: Option<Num>,
    rear: Option<Num>,
    width: Option<Num>,
    mass: Option<Num>,
    inertia: Option<Num>,
    max_speed: Option<Num>,
    max_accel: Option<Num>,
    max_yaw_rate: Option<Num>,
    max_yaw_accel: Option<Num>,
    lag_s: Option<Num>,
    track: Option<Num>,
    loaded: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCorridor {
    points: Spanned<Vec<Spanned<[f64; 2]>>>,
    width: Num,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMapRoute {
    file: String,
    from: String,
    to: String,
    #[serde(default)]
    pick: Option<String>,
    #[serde(default)]
    drop: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    #[serde(rename = "box")]
    bbox: Spanned<[f64; 4]>,
    #[serde(default)]
    yaw: Option<Num>,
    #[serde(default)]
    moves: Option<Spanned<Vec<Spanned<[f64; 3]>>>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLidar {
    range: Option<Num>,
    range_min: Option<Num>,
    fov_deg: Option<Num>,
    beams: Option<Spanned<u64>>,
    rate_hz: Option<Num>,
    noise_std: Option<Num>,
    seed: Option<u64>,
    mount: Option<Spanned<[f64; 3]>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLocalization {
    noise_std_m: Option<Num>,
    noise_std_rad: Option<Num>,
    seed: Option<u64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOdometry {
    noise_std: Option<Num>,
    scale_error: Option<Num>,
    seed: Option<u64>,
}

// ---------------------------------------------------------------------------------------------
// Checked: every refusal located, all reported at once.

/// Which values a number may take.
#[derive(Clone, Copy)]
enum Range {
    Positive,
    NonNegative,
    Any,
}

struct Checker<'a> {
    src: &'a Source,
    errors: Vec<Diagnostic>,
}

impl Checker<'_> {
    fn err(&mut self, loc: Location, msg: impl Into<String>) {
        self.errors.push(self.src.error_at(loc, msg));
    }

    /// The value of `n` if it is finite and in `range`, else a located error and `fallback`.
    fn num(&mut self, n: &Num, what: &str, range: Range) -> f64 {
        self.check_value(n.value, n.referenced, what, range)
    }

    fn check_value(&mut self, v: f64, loc: Location, what: &str, range: Range) -> f64 {
        let ok = v.is_finite()
            && match range {
                Range::Positive => v > 0.0,
                Range::NonNegative => v >= 0.0,
                Range::Any => true,
            };
        if !ok {
            let expected = match range {
                Range::Positive => "a positive number",
                Range::NonNegative => "a number ≥ 0",
                Range::Any => "a finite number",
            };
            self.err(loc, format!("`{what}` must be {expected}, got {v}"));
        }
        v
    }

    fn opt(&mut self, n: &Option<Num>, what: &str, range: Range, default: f64) -> f64 {
        match n {
            Some(n) => self.num(n, what, range),
            None => default,
        }
    }

    fn finite_all(&mut self, values: &[f64], loc: Location, what: &str) {
        if values.iter().any(|v| !v.is_finite()) {
            self.err(
                loc,
                format!("`{what}` must hold finite numbers, got {values:?}"),
            );
        }
    }

    fn check(mut self, raw: RawScenario) -> Result<Scenario, Diagnostics> {
        let name = raw.name.clone().unwrap_or_else(|| {
            Path::new(self.src.name())
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| self.src.name().to_string())
        });
        let robot = self.robot(raw.robot.as_ref());
        let mut stations = Vec::new();
        let (corridor, start, goal) = match (&raw.map, &raw.corridor, &raw.start, &raw.goal) {
            (Some(m), None, None, None) => match self.route(m) {
                Some((c, s, g, st)) => {
                    stations = st;
                    (Some(c), s, g)
                }
                None => (None, Pose2::new(0.0, 0.0, 0.0), Point2::new(0.0, 0.0)),
            },
            // A start of its own on the route's map (a forklift parked facing a dead end).
            (Some(m), None, Some(rs), None) => match self.route(m) {
                Some((c, _, g, st)) => {
                    stations = st;
                    let v = rs.value;
                    self.finite_all(&v, rs.referenced, "start");
                    let start = Pose2::new(v[0], v[1], v[2]);
                    if start.x.is_finite()
                        && start.y.is_finite()
                        && !c.geometry().contains(start.position())
                    {
                        self.err(
                            rs.referenced,
                            format!(
                                "start ({}, {}) is outside the map's corridors",
                                start.x, start.y
                            ),
                        );
                    }
                    (Some(c), start, g)
                }
                None => (None, Pose2::new(0.0, 0.0, 0.0), Point2::new(0.0, 0.0)),
            },
            (Some(m), ..) => {
                self.err(
                    m.referenced,
                    "with `map`, the corridor and goal come from the route: leave `corridor` and `goal` out (a `start` may be given)",
                );
                (None, Pose2::new(0.0, 0.0, 0.0), Point2::new(0.0, 0.0))
            }
            (None, Some(c), Some(rs), Some(rg)) => {
                let corridor = self.corridor(c);
                let geometry = corridor.as_ref().map(CorridorSpec::geometry);
                let s = rs.value;
                self.finite_all(&s, rs.referenced, "start");
                let start = Pose2::new(s[0], s[1], s[2]);
                let g = rg.value;
                self.finite_all(&g, rg.referenced, "goal");
                let goal = Point2::new(g[0], g[1]);
                if let Some(geo) = &geometry {
                    if start.x.is_finite() && start.y.is_finite() && !geo.contains(start.position())
                    {
                        self.err(
                            rs.referenced,
                            format!("start ({}, {}) is outside the corridor", start.x, start.y),
                        );
                    }
                    if goal.x.is_finite() && goal.y.is_finite() && !geo.contains(goal) {
                        self.err(
                            rg.referenced,
                            format!("goal ({}, {}) is outside the corridor", goal.x, goal.y),
                        );
                    }
                }
                (corridor, start, goal)
            }
            (None, ..) => {
                let missing: Vec<&str> = [
                    ("corridor", raw.corridor.is_none()),
                    ("start", raw.start.is_none()),
                    ("goal", raw.goal.is_none()),
                ]
                .into_iter()
                .filter(|(_, m)| *m)
                .map(|(k, _)| k)
                .collect();
                self.errors.push(self.src.error(format!(
                    "a scenario needs `corridor`, `start` and `goal` (or a `map` route instead); missing: {}",
                    missing.join(", ")
                )));
                (None, Pose2::new(0.0, 0.0, 0.0), Point2::new(0.0, 0.0))
            }
        };

        let speed_mps = self.num(&raw.speed, "speed", Range::Positive);
        let time_limit_s = self.num(&raw.time_limit_s, "time_limit_s", Range::Positive);
        let obstacles = raw.obstacles.iter().map(|o| self.obstacle(o)).collect();
        let lidar = self.lidar(raw.lidar.as_ref());
        let localization = self.localization(raw.localization.as_ref());
        let odometry = self.odometry(raw.odometry.as_ref());

        match corridor {
            Some(corridor) if self.errors.is_empty() => Ok(Scenario {
                name,
                robot,
                corridor,
                walls: raw.walls.unwrap_or(true),
                start,
                goal,
                speed_mps,
                obstacles,
                lidar,
                localization,
                odometry,
                time_limit_s,
                expect: raw.expect.unwrap_or_default(),
                route: raw.map.as_ref().map(|m| ScenarioRoute {
                    map: Path::new(self.src.name())
                        .parent()
                        .map(Path::to_path_buf)
                        .unwrap_or_default()
                        .join(&m.value.file),
                    from: m.value.from.clone(),
                    to: m.value.to.clone(),
                    pick: m.value.pick.clone(),
                    drop: m.value.drop.clone(),
                }),
                deliveries: raw
                    .map
                    .as_ref()
                    .is_some_and(|m| m.value.pick.is_some())
                    .into(),
                stations,
            }),
            _ => Err(Diagnostics(self.errors)),
        }
    }

    fn robot(&mut self, r: Option<&RawRobot>) -> RobotParams {
        let empty = RawRobot::default();
        let r = r.unwrap_or(&empty);
        let d = RobotParams::default();
        let loaded = r.loaded.unwrap_or(false);
        let (rear_default, width_default) = if loaded {
            (Footprint::LOADED.rear_m, Footprint::LOADED.width_m)
        } else {
            (d.rear_m, d.width_m)
        };
        use Range::*;
        RobotParams {
            front_m: self.opt(&r.front, "robot.front", Positive, d.front_m),
            rear_m: self.opt(&r.rear, "robot.rear", Positive, rear_default),
            width_m: self.opt(&r.width, "robot.width", Positive, width_default),
            mass_kg: self.opt(&r.mass, "robot.mass", Positive, d.mass_kg),
            inertia_kgm2: self.opt(&r.inertia, "robot.inertia", NonNegative, d.inertia_kgm2),
            max_speed_mps: self.opt(&r.max_speed, "robot.max_speed", Positive, d.max_speed_mps),
            max_accel_mps2: self.opt(&r.max_accel, "robot.max_accel", Positive, d.max_accel_mps2),
            max_yaw_rate_rps: self.opt(
                &r.max_yaw_rate,
                "robot.max_yaw_rate",
                Positive,
                d.max_yaw_rate_rps,
            ),
            max_yaw_accel_rps2: self.opt(
                &r.max_yaw_accel,
                "robot.max_yaw_accel",
                Positive,
                d.max_yaw_accel_rps2,
            ),
            lag_s: self.opt(&r.lag_s, "robot.lag_s", NonNegative, d.lag_s),
            track_m: self.opt(&r.track, "robot.track", Positive, d.track_m),
            loaded,
        }
    }

    /// The world of a route on a road map: the route's centre line as the corridor, its
    /// narrowest leg's width, the start node facing the first leg, the goal node.
    #[allow(clippy::type_complexity)]
    fn route(
        &mut self,
        m: &Spanned<RawMapRoute>,
    ) -> Option<(CorridorSpec, Pose2, Point2, Vec<roadmap::Station>)> {
        let r = &m.value;
        let base = Path::new(self.src.name())
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let file = base.join(&r.file);
        let map = match roadmap::RoadMap::load(&file) {
            Ok(map) => map,
            Err(e) => {
                self.errors.extend(e.0);
                return None;
            }
        };
        // A bin to carry: `pick` a pick station, `drop` a drop station, both or neither.
        let station = |key: &Option<String>, kind: roadmap::StationKind| match key {
            None => Ok(()),
            Some(k) => match map.find(k) {
                Ok(n) if map.nodes[n].station.is_some_and(|s| s.kind == kind) => Ok(()),
                Ok(_) => Err(format!(
                    "node `{k}` is not a {} station",
                    match kind {
                        roadmap::StationKind::Pick => "pick",
                        roadmap::StationKind::Drop => "drop",
                    }
                )),
                Err(e) => Err(e.to_string()),
            },
        };
        let checks = [
            station(&r.pick, roadmap::StationKind::Pick),
            station(&r.drop, roadmap::StationKind::Drop),
            if r.pick.is_some() == r.drop.is_some() {
                Ok(())
            } else {
                Err("a bin needs both a `pick` and a `drop` station".into())
            },
        ];
        let mut bad = false;
        for e in checks.into_iter().filter_map(Result::err) {
            self.err(m.referenced, format!("map {}: {e}", file.display()));
            bad = true;
        }
        if bad {
            return None;
        }
        let stations: Vec<roadmap::Station> = map.nodes.iter().filter_map(|n| n.station).collect();
        let (line, width_m) = match roadmap::route_line(&map, &r.from, &r.to) {
            Ok(x) => x,
            Err(e) => {
                self.err(m.referenced, format!("map {}: {e}", file.display()));
                return None;
            }
        };
        if line.len() > msgs::MAX_CORRIDOR_POINTS {
            self.err(
                m.referenced,
                format!(
                    "the route has {} points, a corridor at most {}",
                    line.len(),
                    msgs::MAX_CORRIDOR_POINTS
                ),
            );
            return None;
        }
        // Every physical corridor once (a two-way one is two edges).
        let sections = map
            .edges
            .iter()
            .enumerate()
            .filter(|(i, e)| e.twin.is_none_or(|t| t > *i))
            .map(|(_, e)| (e.line.clone(), e.width_m))
            .collect();
        let (a, b) = (line[0], line[1]);
        let start = Pose2::new(a.x, a.y, (b.y - a.y).atan2(b.x - a.x));
        let goal = line[line.len() - 1];
        Some((
            CorridorSpec {
                points: line,
                width_m,
                sections,
            },
            start,
            goal,
            stations,
        ))
    }

    fn corridor(&mut self, c: &RawCorridor) -> Option<CorridorSpec> {
        let width_m = self.num(&c.width, "corridor.width", Range::Positive);
        let pts = &c.points.value;
        let before = self.errors.len();
        if pts.len() < 2 {
            self.err(
                c.points.referenced,
                format!(
                    "`corridor.points` needs at least 2 points, got {}",
                    pts.len()
                ),
            );
        }
        if pts.len() > msgs::MAX_CORRIDOR_POINTS {
            self.err(
                c.points.referenced,
                format!(
                    "`corridor.points` holds at most {} points, got {}",
                    msgs::MAX_CORRIDOR_POINTS,
                    pts.len()
                ),
            );
        }
        for p in pts {
            self.finite_all(&p.value, p.referenced, "corridor point");
        }
        let points: Vec<Point2> = pts
            .iter()
            .map(|p| Point2::new(p.value[0], p.value[1]))
            .collect();
        for (i, w) in points.windows(2).enumerate() {
            if w[0].dist(w[1]) < 1e-6 {
                self.err(
                    pts[i + 1].referenced,
                    "this corridor point repeats the previous one",
                );
            }
        }
        for (i, w) in points.windows(3).enumerate() {
            let (a, b) = (crate::geom::sub(w[1], w[0]), crate::geom::sub(w[2], w[1]));
            let turn = crate::geom::cross(a, b).atan2(crate::geom::dot(a, b)).abs();
            if turn > 120f64.to_radians() {
                self.err(
                    pts[i + 1].referenced,
                    format!(
                        "the corridor turns by {:.0}° here: at most 120° is supported",
                        turn.to_degrees()
                    ),
                );
            }
        }
        (self.errors.len() == before && width_m.is_finite() && width_m > 0.0).then_some(
            CorridorSpec {
                points,
                width_m,
                sections: Vec::new(),
            },
        )
    }

    fn obstacle(&mut self, o: &RawObstacle) -> Obstacle {
        let [x, y, sx, sy] = o.bbox.value;
        let loc = o.bbox.referenced;
        self.finite_all(&o.bbox.value, loc, "box");
        if !(sx > 0.0 && sy > 0.0) {
            self.err(
                loc,
                format!("a box's size must be positive, got {sx} × {sy}"),
            );
        }
        let yaw_rad = match &o.yaw {
            Some(y) => self.num(y, "yaw", Range::Any),
            None => 0.0,
        };
        let motion = match &o.moves {
            None => Motion::Static(Point2::new(x, y)),
            Some(moves) => {
                if moves.value.is_empty() {
                    self.err(
                        moves.referenced,
                        "`moves` needs at least one waypoint [t, x, y]",
                    );
                }
                let mut prev: Option<f64> = None;
                let mut w = Vec::with_capacity(moves.value.len());
                for m in &moves.value {
                    let [t, x, y] = m.value;
                    self.finite_all(&m.value, m.referenced, "move");
                    if let Some(p) = prev
                        && t <= p
                    {
                        self.err(
                            m.referenced,
                            format!("`moves` times must increase: {t} s comes after {p} s"),
                        );
                    }
                    prev = Some(t);
                    w.push(Waypoint {
                        t_s: t,
                        at: Point2::new(x, y),
                    });
                }
                Motion::Waypoints(w)
            }
        };
        Obstacle {
            size_x_m: sx,
            size_y_m: sy,
            yaw_rad,
            motion,
        }
    }

    fn lidar(&mut self, l: Option<&RawLidar>) -> LidarParams {
        let empty = RawLidar::default();
        let l = l.unwrap_or(&empty);
        let d = LidarParams::default();
        use Range::*;
        let beams = match &l.beams {
            None => d.beams,
            Some(b) => {
                if b.value < 1 || b.value > msgs::MAX_BEAMS as u64 {
                    self.err(
                        b.referenced,
                        format!(
                            "`lidar.beams` must be 1 to {}, got {}",
                            msgs::MAX_BEAMS,
                            b.value
                        ),
                    );
                }
                b.value.clamp(1, msgs::MAX_BEAMS as u64) as usize
            }
        };
        let fov_deg = self.opt(&l.fov_deg, "lidar.fov_deg", Positive, d.fov_deg);
        if let Some(f) = &l.fov_deg
            && fov_deg > 360.0
        {
            self.err(
                f.referenced,
                format!("`lidar.fov_deg` must be at most 360, got {fov_deg}"),
            );
        }
        let mount = match &l.mount {
            None => d.mount,
            Some(m) => {
                self.finite_all(&m.value, m.referenced, "lidar.mount");
                Pose2::new(m.value[0], m.value[1], m.value[2])
            }
        };
        LidarParams {
            range_m: self.opt(&l.range, "lidar.range", Positive, d.range_m),
            range_min_m: self.opt(&l.range_min, "lidar.range_min", NonNegative, d.range_min_m),
            fov_deg,
            beams,
            rate_hz: self.opt(&l.rate_hz, "lidar.rate_hz", Positive, d.rate_hz),
            noise_std_m: self.opt(&l.noise_std, "lidar.noise_std", NonNegative, d.noise_std_m),
            seed: l.seed.unwrap_or(d.seed),
            mount,
        }
    }

    fn localization(&mut self, l: Option<&RawLocalization>) -> LocalizationNoise {
        let d = LocalizationNoise::default();
        let Some(l) = l else { return d };
        LocalizationNoise {
            std_m: self.opt(
                &l.noise_std_m,
                "localization.noise_std_m",
                Range::NonNegative,
                d.std_m,
            ),
            std_rad: self.opt(
                &l.noise_std_rad,
                "localization.noise_std_rad",
                Range::NonNegative,
                d.std_rad,
            ),
            seed: l.seed.unwrap_or(d.seed),
        }
    }

    fn odometry(&mut self, o: Option<&RawOdometry>) -> OdometryNoise {
        let d = OdometryNoise::default();
        let Some(o) = o else { return d };
        OdometryNoise {
            noise_std: self.opt(
                &o.noise_std,
                "odometry.noise_std",
                Range::NonNegative,
                d.noise_std,
            ),
            scale_error: self.opt(
                &o.scale_error,
                "odometry.scale_error",
                Range::Any,
                d.scale_error,
            ),
            seed: o.seed.unwrap_or(d.seed),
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
