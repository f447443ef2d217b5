//! A scenario file checked as a whole: raw structs that keep every value's position, then every
//! refusal located at its value, all at once.

use std::path::Path;

use config::{Diagnostic, Diagnostics, Location, Source, Spanned};
use forklift::Footprint;
use msgs::{Point2, Pose2};
use serde::Deserialize;

use super::{
    CorridorSpec, EmergencyStopScript, Expect, LidarParams, LocalizationNoise, Motion, Obstacle,
    OdometryNoise, RobotParams, Scenario, ScenarioRoute, Waypoint,
};

// ---------------------------------------------------------------------------------------------
// Raw: what the file says, with positions.

type Num = Spanned<f64>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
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
    #[serde(default)]
    emergency_stop: Option<RawEmergencyStop>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEmergencyStop {
    at_s: Num,
    #[serde(default)]
    release_s: Option<Num>,
    #[serde(default)]
    reset_s: Vec<Num>,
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

pub(super) struct Checker<'a> {
    pub(super) src: &'a Source,
    pub(super) errors: Vec<Diagnostic>,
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

    pub(super) fn check(mut self, raw: RawScenario) -> Result<Scenario, Diagnostics> {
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
        let emergency_stop = raw.emergency_stop.as_ref().map(|e| self.emergency_stop(e));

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
                emergency_stop,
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

    fn emergency_stop(&mut self, e: &RawEmergencyStop) -> EmergencyStopScript {
        let at_s = self.num(&e.at_s, "emergency_stop.at_s", Range::NonNegative);
        let release_s = e.release_s.as_ref().map(|r| {
            let t = self.num(r, "emergency_stop.release_s", Range::NonNegative);
            if t <= at_s {
                self.err(
                    r.referenced,
                    format!(
                        "`emergency_stop.release_s` must come after `at_s` ({at_s} s), got {t} s"
                    ),
                );
            }
            t
        });
        let reset_s = e
            .reset_s
            .iter()
            .map(|r| self.num(r, "emergency_stop.reset_s", Range::NonNegative))
            .collect();
        EmergencyStopScript {
            at_s,
            release_s,
            reset_s,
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
