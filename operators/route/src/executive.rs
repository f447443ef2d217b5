//! The mission executive of the `route` operator, as a state machine of plain values: the
//! forklift's pose, the FSM's state, the forks' state and a fleet manager's orders go in
//! ([`Executive::on_pose`], [`Executive::on_state`], [`Executive::on_forks`]); the missions to
//! send, the fork commands, the progress and the log lines come out as [`Action`]s, in the order
//! they are to be sent. Time is the stamps of the poses and states, never a clock.
//!
//! A route is a queue of stages: travel to a node (its legs, see [`crate::legs`], sent one at a
//! time; the next goes out when the FSM reports the current one arrived; each is re-sent every
//! [`RouteParams::repeat_s`] for late joiners, the id staying the same), dock at a station (a
//! slow straight mission onto its pose), lift or lower the forks once the forklift stands still
//! (within [`FORKS_TIMEOUT_S`], or it stops there), back out of the station to the node before
//! it, and under a fleet manager follow a stretch of the granted path (see the `fleet` module).
//!
//! A corridor found closed: when the FSM has been in Stop on a leg for
//! [`RouteParams::blocked_after_s`], the leg's corridor is taken as closed — the forklift backs
//! out along it, in reverse, to the node it came from, and the route is planned again from there
//! without it. With no other way, it stays stopped at that node and says so. Under a fleet
//! manager no corridor is ever taken as closed: a forklift stopped behind another waits.

use std::collections::VecDeque;

use msgs::{Frame, Header, Mission, NavState, Point2};
use roadmap::orders::Progress;
use roadmap::{EdgeIx, NodeIx, RoadMap, Router, StationKind};

use crate::legs::{self, Leg};
use crate::params::RouteParams;

mod fleet;
#[cfg(test)]
mod tests;

use fleet::FleetRun;

/// The forks must have done what they were told within this long, s of graph time (counted from
/// the moment the forklift docked; forks that never report time out too).
pub const FORKS_TIMEOUT_S: f64 = 10.0;
/// The forks move only once the forklift stands still: slower than this, m/s.
pub const STILL_MPS: f64 = 0.005;

/// A pose of the forklift (its odometry).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Stamp, ns of graph time.
    pub stamp_ns: u64,
    /// Where the control point is, map frame, m.
    pub position: Point2,
    /// Heading, rad.
    pub yaw: f64,
    /// Forward speed, m/s.
    pub speed_mps: f64,
}

/// What the FSM reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsmReport {
    /// Stamp, ns of graph time.
    pub stamp_ns: u64,
    /// The mission it is carrying out.
    pub mission_id: u32,
    /// Its state.
    pub state: NavState,
}

/// What the forks report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForksReport {
    /// Lifted (else lowered).
    pub lifted: bool,
    /// A bin is on them.
    pub loaded: bool,
}

/// What the executive decided, in the order to carry it out.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Send this mission (stamped; boxed, it is a kilobyte).
    Mission(Box<Mission>),
    /// Send this fork command (stamped).
    Forks(msgs::Forks),
    /// Tell the fleet manager this progress, stamped `header`.
    Progress {
        /// The progress.
        progress: Progress,
        /// The stamp for its message.
        header: Header,
    },
    /// A line for the log.
    Log(String),
}

/// What comes after the current travel.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Drive the route to node `to`, loaded or not.
    Travel { to: NodeIx, loaded: bool },
    /// Dock at `station`'s pose, lift (or lower) the forks, back out.
    Dock { station: NodeIx, lift: bool },
    /// Drive the fleet's path from its pass `first` up to (not including) pass `end`.
    Follow { first: usize, end: usize },
}

/// What the executive is doing.
#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// Sending the legs, `current` the one being driven.
    Driving,
    /// Backing out of the closed corridor of edge `edge` to its start node.
    BackingOut { edge: EdgeIx, mission: Box<Mission> },
    /// Driving forward onto a station's pose.
    Docking {
        mission: Box<Mission>,
        station: NodeIx,
        lift: bool,
    },
    /// Docked; the forks told to lift (or lower) since `since_ns` (docked then).
    Forking {
        station: NodeIx,
        lift: bool,
        since_ns: u64,
    },
    /// Backing out of the station to the node before it.
    Undocking { mission: Box<Mission>, to: NodeIx },
    /// The goal reached, or no way on: nothing new to send.
    Done,
}

/// The `route` operator's executive: a route (or a fleet manager's grants) carried out stage by
/// stage, one input at a time.
#[derive(Debug, Clone)]
pub struct Executive {
    map: RoadMap,
    /// The current travel's target node.
    goal: NodeIx,
    loaded: bool,
    /// The edges taken as closed.
    blocked: Vec<bool>,
    legs: Vec<Leg>,
    current: usize,
    phase: Phase,
    stages: VecDeque<Stage>,
    /// The node the forklift is at between stages.
    at: NodeIx,
    /// The last edge driven into `at`.
    last_edge: Option<EdgeIx>,
    /// The last mission sent (held while the forks work, or once done).
    held: Option<Mission>,
    next_id: u32,
    /// [`RouteParams::repeat_s`], ns.
    repeat_ns: u64,
    /// [`RouteParams::blocked_after_s`], ns.
    blocked_after_ns: u64,
    last_sent_ns: Option<u64>,
    /// The next message's sequence number.
    seq: u64,
    /// The newest pose's stamp, ns.
    now_ns: u64,
    /// Since when the FSM has reported Stop on the current leg.
    stop_since_ns: Option<u64>,
    /// The forks' last report (for saying why, when they time out).
    last_forks: Option<ForksReport>,
    /// The last pose's position.
    position: Point2,
    /// The last pose's forward speed, m/s.
    speed_mps: f64,
    /// The last pose's heading, rad.
    yaw: f64,
    /// Whether a leg stopped on too long is taken as closed (not under a fleet manager).
    close_corridors: bool,
    /// Under a fleet manager: the grant being driven.
    fleet: Option<FleetRun>,
    /// The actions decided and not handed out yet.
    out: Vec<Action>,
}

impl Executive {
    /// The executive of the route from `from` to `to` (names or ids) on `map`, with the tunables
    /// of `p` (its `map`, `from` and `to` are not used). With `p.pick` and `p.drop` the route is
    /// a mission: to the pick station, dock there (forward, slowly, to the station's pose), lift
    /// the forks, back out to the node before the station, carry the bin to the drop station,
    /// dock, lower, back out, then on to `to`. The first way must exist: refused here, not found
    /// out on the way.
    ///
    /// What the first stages log comes with the first actions handed out (or from
    /// [`Executive::take_actions`]).
    pub fn for_route(
        map: RoadMap,
        from: &str,
        to: &str,
        p: &RouteParams,
    ) -> Result<Executive, String> {
        let timing = p.timing()?;
        let a = map.find(from).map_err(|e| e.to_string())?;
        let b = map.find(to).map_err(|e| e.to_string())?;
        let mut stages = VecDeque::new();
        match (&p.pick, &p.drop) {
            (None, None) => {}
            (Some(pick), Some(drop)) => {
                let station = |key: &str, kind: StationKind| -> Result<NodeIx, String> {
                    let n = map.find(key).map_err(|e| e.to_string())?;
                    match map.nodes[n].station {
                        Some(s) if s.kind == kind => Ok(n),
                        _ => Err(format!("node `{key}` is not a {kind:?} station")),
                    }
                };
                let (pk, dr) = (
                    station(pick, StationKind::Pick)?,
                    station(drop, StationKind::Drop)?,
                );
                stages.push_back(Stage::Travel {
                    to: pk,
                    loaded: p.loaded,
                });
                stages.push_back(Stage::Dock {
                    station: pk,
                    lift: true,
                });
                stages.push_back(Stage::Travel {
                    to: dr,
                    loaded: true,
                });
                stages.push_back(Stage::Dock {
                    station: dr,
                    lift: false,
                });
            }
            _ => return Err("a bin needs both `pick` and `drop`".into()),
        }
        stages.push_back(Stage::Travel {
            to: b,
            loaded: p.loaded && p.pick.is_none(),
        });
        let blocked = vec![false; map.edges.len()];
        let mut x = Executive {
            map,
            goal: a,
            loaded: p.loaded,
            blocked,
            next_id: 1,
            legs: Vec::new(),
            current: 0,
            phase: Phase::Done,
            stages,
            at: a,
            last_edge: None,
            held: None,
            repeat_ns: timing.repeat_ns,
            blocked_after_ns: timing.blocked_after_ns,
            last_sent_ns: None,
            seq: 0,
            now_ns: 0,
            stop_since_ns: None,
            last_forks: None,
            position: Point2::default(),
            speed_mps: 0.0,
            yaw: 0.0,
            close_corridors: true,
            fleet: None,
            out: Vec::new(),
        };
        if let Some(Stage::Travel { to, .. }) = x.stages.front().copied()
            && to != a
        {
            Router::new()
                .route(&x.map, a, to, |_| false)
                .map_err(|e| format!("{from} → {}: {e}", x.label(to)))?;
        }
        x.advance();
        Ok(x)
    }

    /// The executive of a forklift that a fleet manager drives, standing at node `at` of `map`,
    /// with the tunables of `p` (its `map`, `from`, `to`, `pick` and `drop` are not used): it
    /// waits for orders (see [`Executive::on_pose`]); no corridor is ever taken as closed.
    pub fn for_fleet(map: RoadMap, at: NodeIx, p: &RouteParams) -> Result<Executive, String> {
        let mut p = p.clone();
        p.pick = None;
        p.drop = None;
        let label = map
            .nodes
            .get(at)
            .map(|n| n.label())
            .ok_or_else(|| format!("no node {at}"))?;
        let mut x = Executive::for_route(map, &label, &label, &p)?;
        x.under_manager();
        Ok(x)
    }

    /// From now on a fleet manager drives this forklift: no corridor is taken as closed any more
    /// (a forklift stopped behind another waits). Its orders come with the poses.
    pub fn under_manager(&mut self) {
        self.close_corridors = false;
    }

    /// The road map.
    pub fn map(&self) -> &RoadMap {
        &self.map
    }

    /// The actions decided and not handed out yet (after building: the first stages' log
    /// lines); each `on_…` hands these out first.
    pub fn take_actions(&mut self) -> Vec<Action> {
        std::mem::take(&mut self.out)
    }

    /// A pose. Under a fleet manager, `orders` are its orders as they stand: a new grant is
    /// taken once the last one is done, the limit always, and the progress goes back
    /// ([`Action::Progress`]). Then the mission in force goes out if it is due (every
    /// [`RouteParams::repeat_s`], or at once when the fleet's limit moved its goal); while the
    /// forks work, the mission and the fork command go out on every pose, the command only once
    /// the forklift stands still ([`STILL_MPS`]).
    pub fn on_pose(&mut self, pose: Pose, orders: Option<&roadmap::orders::Orders>) -> Vec<Action> {
        self.now_ns = self.now_ns.max(pose.stamp_ns);
        self.position = pose.position;
        self.speed_mps = pose.speed_mps;
        self.yaw = pose.yaw;
        if let Some(orders) = orders {
            self.exchange(orders);
        }
        // The forks silent for their whole timeout: stopped there too, not waiting for ever.
        if let Phase::Forking {
            station,
            lift,
            since_ns,
        } = self.phase
            && self.forks_overdue(since_ns)
        {
            self.forks_failed(station, lift);
            return self.take_actions();
        }
        let forking = matches!(self.phase, Phase::Forking { .. });
        self.send(forking);
        self.take_actions()
    }

    /// The FSM's state. Only a report on the mission in force counts: Arrived ends the leg (the
    /// next one, or the next stage), the docking (the forks next), the undocking or the backing
    /// out (the route again, without the closed corridor); Stop on a leg for
    /// [`RouteParams::blocked_after_s`] closes its corridor. At the end of what a fleet manager
    /// has granted so far, Arrived waits there.
    pub fn on_state(&mut self, s: FsmReport) -> Vec<Action> {
        let Some(m) = self.mission() else {
            return self.take_actions();
        };
        if s.mission_id != m.id {
            return self.take_actions();
        }
        let stamp = s.stamp_ns;
        let stopped_ns = if s.state == NavState::Stop {
            stamp.saturating_sub(*self.stop_since_ns.get_or_insert(stamp))
        } else {
            self.stop_since_ns = None;
            0
        };
        let cut = self.fleet.as_ref().is_some_and(|f| f.cut.is_some());
        match (&self.phase, s.state) {
            // At the end of what the fleet manager has granted so far: wait there.
            (Phase::Driving, NavState::Arrived) if cut => {}
            (Phase::Driving, NavState::Arrived) => {
                if self.current + 1 < self.legs.len() {
                    self.current += 1;
                } else {
                    self.at = self.goal;
                    self.last_edge = self.legs[self.current].edges.last().copied();
                    self.advance();
                }
                self.send(true);
            }
            (Phase::Docking { station, lift, .. }, NavState::Arrived) => {
                let (station, lift) = (*station, *lift);
                self.phase = Phase::Forking {
                    station,
                    lift,
                    since_ns: self.now_ns,
                };
                self.last_forks = None;
                self.send(true);
            }
            (Phase::Undocking { .. }, NavState::Arrived) if cut => {}
            (Phase::Undocking { to, .. }, NavState::Arrived) => {
                self.at = *to;
                self.last_edge = None;
                self.advance();
                self.send(true);
            }
            (Phase::Driving, NavState::Stop)
                if stopped_ns >= self.blocked_after_ns && self.close_corridors =>
            {
                self.stop_since_ns = None;
                let edge = self.edge_here();
                self.back_out(edge);
                self.send(true);
            }
            (Phase::BackingOut { edge, .. }, NavState::Arrived) => {
                let edge = *edge;
                self.reroute(edge);
                self.send(true);
            }
            _ => {}
        }
        self.take_actions()
    }

    /// The forks' state, while they work at a station: the bin picked up (or set down) ends the
    /// fork work (back out of the station next); anything else for [`FORKS_TIMEOUT_S`] since
    /// docking stops the forklift there, the rest of the route given up (so does silence: see
    /// [`Executive::on_pose`]).
    pub fn on_forks(&mut self, f: ForksReport) -> Vec<Action> {
        let Phase::Forking {
            station,
            lift,
            since_ns,
        } = self.phase
        else {
            return self.take_actions();
        };
        self.last_forks = Some(f);
        let what = if lift { "picked up" } else { "set down" };
        if f.lifted == lift && f.loaded == lift {
            self.log(format!("bin {what} at {}", self.label(station)));
            self.loaded = lift;
            if let Some(f) = &mut self.fleet {
                f.tasks_done += 1;
            }
            self.undock(station);
            self.send(true);
        } else if self.forks_overdue(since_ns) {
            self.forks_failed(station, lift);
        }
        self.take_actions()
    }

    /// Whether forks told at `since_ns` have had their [`FORKS_TIMEOUT_S`].
    fn forks_overdue(&self, since_ns: u64) -> bool {
        self.now_ns.saturating_sub(since_ns) as f64 * 1e-9 >= FORKS_TIMEOUT_S
    }

    /// The forks did not do their work within [`FORKS_TIMEOUT_S`]: stopped at `station`, the rest
    /// of the route given up, saying why.
    fn forks_failed(&mut self, station: NodeIx, lift: bool) {
        let what = if lift { "picked up" } else { "set down" };
        let state = match self.last_forks {
            Some(f) => format!(
                "forks {}, {}",
                if f.lifted { "up" } else { "down" },
                if f.loaded { "loaded" } else { "empty" }
            ),
            None => "no forks state came".to_string(),
        };
        self.log(format!(
            "stopped at {}: no bin {what} within {FORKS_TIMEOUT_S} s ({state})",
            self.label(station)
        ));
        self.stages.clear();
        self.phase = Phase::Done;
    }

    fn log(&mut self, line: String) {
        self.out.push(Action::Log(line));
    }

    fn label(&self, n: NodeIx) -> String {
        self.map.nodes[n].label()
    }

    /// A fresh mission id.
    fn take_id(&mut self) -> u32 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    /// The mission in force, if any.
    fn mission(&self) -> Option<Mission> {
        match &self.phase {
            Phase::Driving => self.legs.get(self.current).map(|l| l.mission),
            Phase::BackingOut { mission, .. }
            | Phase::Docking { mission, .. }
            | Phase::Undocking { mission, .. } => Some(**mission),
            Phase::Forking { .. } | Phase::Done => self.held,
        }
    }

    /// Sends the mission in force when due (or `force`d), and while the forks work and the
    /// forklift stands still, the fork command.
    fn send(&mut self, force: bool) {
        let force = self.apply_limit() || force;
        let due = force
            || self
                .last_sent_ns
                .is_none_or(|t| self.now_ns.saturating_sub(t) >= self.repeat_ns);
        let Some(mut m) = self.mission() else {
            return;
        };
        self.held = Some(m);
        if due {
            m.header = Header::new(self.now_ns, self.seq, Frame::Map);
            self.seq += 1;
            self.last_sent_ns = Some(self.now_ns);
            self.out.push(Action::Mission(Box::new(m)));
        }
        if let Phase::Forking { lift, .. } = self.phase
            && self.speed_mps.abs() < STILL_MPS
        {
            self.out.push(Action::Forks(msgs::Forks {
                header: Header::new(self.now_ns, self.seq, Frame::Base),
                lifted: lift.into(),
                loaded: 0,
            }));
        }
    }

    /// On to the next stage (or done).
    fn advance(&mut self) {
        while let Some(stage) = self.stages.pop_front() {
            match stage {
                Stage::Travel { to, loaded } => {
                    self.loaded = loaded;
                    self.goal = to;
                    if to == self.at {
                        continue;
                    }
                    match legs::plan(&self.map, self.at, to, &self.blocked, self.next_id, loaded) {
                        Ok(legs) => {
                            self.next_id += legs.len() as u32;
                            self.legs = legs;
                            self.current = 0;
                            self.phase = Phase::Driving;
                            return;
                        }
                        Err(e) => {
                            self.log(format!(
                                "stopped at {}: to {}: {e}",
                                self.label(self.at),
                                self.label(to)
                            ));
                            self.stages.clear();
                            self.phase = Phase::Done;
                            return;
                        }
                    }
                }
                Stage::Follow { first, end } => {
                    if self.follow(first, end) {
                        return;
                    }
                }
                Stage::Dock { station, lift } => {
                    let Some(mission) = legs::dock(
                        &self.map,
                        station,
                        self.last_edge,
                        self.next_id,
                        self.loaded,
                    ) else {
                        continue;
                    };
                    self.next_id += 1;
                    self.log(format!(
                        "docking at {} to {} a bin",
                        self.label(station),
                        if lift { "pick up" } else { "set down" }
                    ));
                    self.phase = Phase::Docking {
                        mission: Box::new(mission),
                        station,
                        lift,
                    };
                    return;
                }
            }
        }
        self.phase = Phase::Done;
    }

    /// Docked and the forks done: back out to the node before the station (with no edge driven
    /// into it, straight on to the next stage).
    fn undock(&mut self, station: NodeIx) {
        let Some(edge) = self.last_edge else {
            self.advance();
            return;
        };
        let to = self.map.edges[edge].from;
        let id = self.take_id();
        let mission = legs::undock(&self.map, station, edge, id, self.loaded);
        if let Some(f) = &mut self.fleet {
            f.cut = None;
        }
        self.phase = Phase::Undocking {
            mission: Box::new(mission),
            to,
        };
    }

    /// Of the current leg's edges, the one the forklift is on (nearest its last pose).
    fn edge_here(&self) -> EdgeIx {
        let edges = &self.legs[self.current].edges;
        // The projection is onto the segments themselves, so its offset is the distance.
        let dist = |e: EdgeIx| {
            msgs::polyline::project(&self.map.edges[e].line, self.position)
                .map_or(f64::INFINITY, |p| p.lateral_m.abs())
        };
        edges
            .iter()
            .copied()
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
            .unwrap_or(edges[0])
    }

    /// The leg's corridor is closed (both directions): back out of it, in reverse, to its start
    /// node.
    fn back_out(&mut self, edge: EdgeIx) {
        let e = &self.map.edges[edge];
        let (from, to, twin, label) = (e.from, e.to, e.twin, e.label());
        self.blocked[edge] = true;
        if let Some(t) = twin {
            self.blocked[t] = true;
        }
        let id = self.take_id();
        let mission = legs::back_out(&self.map, edge, id, self.loaded);
        self.log(format!(
            "corridor {label} ({} → {}) is closed: backing out to {}",
            self.label(from),
            self.label(to),
            self.label(from)
        ));
        self.phase = Phase::BackingOut {
            edge,
            mission: Box::new(mission),
        };
    }

    /// Out of the closed corridor: the route again from its start node, without it. With no
    /// other way, done there (the backing-out mission held).
    fn reroute(&mut self, edge: EdgeIx) {
        let from = self.map.edges[edge].from;
        let planned = legs::plan(
            &self.map,
            from,
            self.goal,
            &self.blocked,
            self.next_id,
            self.loaded,
        );
        match planned {
            Ok(legs) => {
                self.next_id += legs.len() as u32;
                let names: Vec<String> = std::iter::once(from)
                    .chain(
                        legs.iter()
                            .map(|l| self.map.edges[l.edges[l.edges.len() - 1]].to),
                    )
                    .map(|n| self.label(n))
                    .collect();
                self.log(format!("rerouted: {}", names.join(" → ")));
                self.legs = legs;
                self.current = 0;
                self.phase = Phase::Driving;
            }
            Err(e) => {
                self.log(format!(
                    "stopped at {}: to {}: {e}",
                    self.label(from),
                    self.label(self.goal)
                ));
                if let Phase::BackingOut { mission, .. } = &self.phase {
                    // Hold the node backed out to.
                    self.legs = vec![Leg {
                        mission: **mission,
                        edges: vec![edge],
                    }];
                }
                self.phase = Phase::Done;
            }
        }
    }
}
