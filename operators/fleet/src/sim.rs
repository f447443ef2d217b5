//! A graph-level fleet simulation: robots drive edges at their speed limits and stand at nodes
//! (no lidar, no local planning), serving a seeded stream of pick → drop missions, either
//! through the [`FleetManager`] or with collisions ignored (every robot drives its shortest
//! route at once: the throughput peer). Event-driven: the clock jumps from one robot becoming
//! free to the next.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::time::Instant;

use roadmap::generate::SplitMix;
use roadmap::{NodeIx, RoadMap, Router, StationKind};

use crate::check::{Conflicts, Drive, Trajectory, check};
use crate::manager::{FleetError, FleetManager, Safety, Stop};

/// How the robots get their way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Mode {
    /// Through the fleet manager's reservations.
    Reserved,
    /// Shortest routes, driven at once, nobody looking out for anybody.
    Ignored,
}

/// What to simulate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SimConfig {
    /// Robots.
    pub robots: usize,
    /// Simulated time, h.
    pub hours: f64,
    /// Seed of the start positions and the missions.
    pub seed: u64,
    /// Dwell at the pick and at the drop station, s.
    pub dwell_s: f64,
    /// A refused robot asks again after this long, s.
    pub retry_s: f64,
    /// Nobody moving for this long while a robot waits for a grant counts as a deadlock
    /// (and ends the run), s.
    pub stall_s: f64,
    /// A robot refused for this long moves aside to a random free node nearby, s.
    pub give_way_s: f64,
    /// Missions known ahead (the queue the manager assigns from).
    pub queue: usize,
    /// Missions of the queue tried, oldest first, when a robot is free.
    pub tries: usize,
    /// Grant a mission in two legs (to the pick, then to the drop), so that a drop station is
    /// held open-ended only while the robot is loaded; otherwise in one grant.
    pub split_legs: bool,
    /// Safety distances (of the manager and of the checker).
    pub safety: Safety,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            robots: 10,
            hours: 1.0,
            seed: 1,
            dwell_s: 20.0,
            retry_s: 10.0,
            stall_s: 1800.0,
            give_way_s: 120.0,
            queue: 32,
            tries: 32,
            split_legs: true,
            safety: Safety::default(),
        }
    }
}

/// What a run gave.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimReport {
    /// How the robots got their way.
    pub mode: Mode,
    /// Robots.
    pub robots: usize,
    /// Simulated time, h.
    pub hours: f64,
    /// Missions finished (drop dwell over) within the simulated time.
    pub missions: u64,
    /// `missions / hours`.
    pub missions_per_hour: f64,
    /// Per finished mission: time from being free to the end of the drop dwell, less the
    /// driving and dwelling at the speed limits (refusals and waits at nodes), s: mean.
    pub mean_wait_s: f64,
    /// The same, 99th percentile, s.
    pub p99_wait_s: f64,
    /// What the conflict checker found in the trajectories.
    pub conflicts: Conflicts,
    /// Stalls: nobody moving for [`SimConfig::stall_s`] while a robot waits for a grant.
    pub deadlocks: u64,
    /// Decisions: each time a free robot is served (the queue's missions tried in turn until
    /// one is granted, or a clearing move, or nothing).
    pub decisions: u64,
    /// Requests to the manager within them (granted or refused).
    pub requests: u64,
    /// Refused requests.
    pub refusals: u64,
    /// Refusals because a stop was held by a parked robot.
    pub refused_goal_held: u64,
    /// Refusals because no route led around the parked robots.
    pub refused_no_route: u64,
    /// Moves of robots off a station to a holding point, when no mission fitted.
    pub clearing_moves: u64,
    /// Longest time a robot waited for a grant, s.
    pub max_refused_s: f64,
    /// Time per decision (every request it makes: routing, scheduling, reserving), ms: median.
    pub decision_p50_ms: f64,
    /// 99th percentile, ms.
    pub decision_p99_ms: f64,
    /// Maximum, ms.
    pub decision_max_ms: f64,
    /// Time per shortest-route query (the collisions-ignored run), ms: median.
    pub route_p50_ms: f64,
    /// 99th percentile, ms.
    pub route_p99_ms: f64,
}

/// A run's report and the robots' trajectories.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutcome {
    /// The figures.
    pub report: SimReport,
    /// Each robot's motion.
    pub trajectories: Vec<Trajectory>,
}

/// The `p`-th percentile (nearest rank) of `xs` (sorted here), 0 for none.
pub fn percentile(xs: &mut [f64], p: f64) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    xs.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * xs.len() as f64).ceil() as usize;
    xs[rank.clamp(1, xs.len()) - 1]
}

/// `n` distinct start nodes, holding points and stations, drawn with `seed`.
pub fn starts(map: &RoadMap, n: usize, seed: u64) -> Result<Vec<NodeIx>, FleetError> {
    let mut c: Vec<NodeIx> = (0..map.nodes.len())
        .filter(|&i| map.nodes[i].holding || map.nodes[i].station.is_some())
        .collect();
    if c.len() < n {
        return Err(FleetError::NoSchedule);
    }
    let mut rng = SplitMix(seed ^ 0x5EED_57A2);
    for i in (1..c.len()).rev() {
        c.swap(i, rng.below(i + 1));
    }
    c.truncate(n);
    Ok(c)
}

/// A seeded stream of pick → drop missions.
#[derive(Debug, Clone)]
struct Missions {
    picks: Vec<NodeIx>,
    drops: Vec<NodeIx>,
    rng: SplitMix,
}

impl Missions {
    fn new(map: &RoadMap, seed: u64) -> Result<Self, FleetError> {
        let of = |k: StationKind| -> Vec<NodeIx> {
            (0..map.nodes.len())
                .filter(|&i| map.nodes[i].station.is_some_and(|s| s.kind == k))
                .collect()
        };
        let (picks, drops) = (of(StationKind::Pick), of(StationKind::Drop));
        if picks.is_empty() || drops.is_empty() {
            return Err(FleetError::NoSchedule);
        }
        Ok(Self {
            picks,
            drops,
            rng: SplitMix(seed ^ 0x0A11_5510),
        })
    }

    fn next(&mut self) -> (NodeIx, NodeIx) {
        let p = self.picks[self.rng.below(self.picks.len())];
        let d = self.drops[self.rng.below(self.drops.len())];
        (p, d)
    }
}

/// Grants robot `r` (free at `now` on node `here`) a move off it: to one of the four nearest
/// free holding points it can reach, or else to one of the eight nearest free plain nodes
/// (neither station nor holding point), if any; in random order with `rng`.
fn clear_station(
    fm: &mut FleetManager<'_>,
    map: &RoadMap,
    holding: &[NodeIx],
    r: usize,
    here: NodeIx,
    now: f64,
    mut rng: Option<&mut SplitMix>,
) -> Option<crate::manager::Grant> {
    let p = map.nodes[here].position;
    let nearest = |fm: &FleetManager<'_>, cands: &mut dyn Iterator<Item = NodeIx>, k: usize| {
        let mut free: Vec<(f64, NodeIx)> = cands
            .filter(|&h| h != here && fm.parked_on(h).is_none())
            .map(|h| (map.nodes[h].position.dist(p), h))
            .collect();
        free.sort_by(|a, b| a.0.total_cmp(&b.0));
        free.truncate(k);
        free
    };
    let mut shuffle = |v: &mut Vec<(f64, NodeIx)>| {
        if let Some(rng) = rng.as_deref_mut() {
            for i in (1..v.len()).rev() {
                v.swap(i, rng.below(i + 1));
            }
        }
    };
    let go = |fm: &mut FleetManager<'_>, h: NodeIx| {
        fm.request(
            r,
            now,
            &[Stop {
                node: h,
                dwell_s: 0.0,
            }],
        )
        .ok()
    };
    let mut near_holding = nearest(fm, &mut holding.iter().copied(), 4);
    shuffle(&mut near_holding);
    if let Some(g) = near_holding.iter().find_map(|&(_, h)| go(fm, h)) {
        return Some(g);
    }
    let mut plain =
        (0..map.nodes.len()).filter(|&i| !map.nodes[i].holding && map.nodes[i].station.is_none());
    let mut near_plain = nearest(fm, &mut plain, 8);
    shuffle(&mut near_plain);
    near_plain.iter().find_map(|&(_, h)| go(fm, h))
}

/// Runs the fleet on `map`.
pub fn run(map: &RoadMap, cfg: &SimConfig, mode: Mode) -> Result<SimOutcome, FleetError> {
    let starts = starts(map, cfg.robots, cfg.seed)?;
    let mut missions = Missions::new(map, cfg.seed)?;
    let mut queue: VecDeque<(NodeIx, NodeIx)> =
        (0..cfg.queue.max(1)).map(|_| missions.next()).collect();
    let horizon = cfg.hours * 3600.0;
    let mut trajs: Vec<Trajectory> = starts
        .iter()
        .map(|&s| Trajectory {
            start: s,
            drives: Vec::new(),
        })
        .collect();
    let mut events: BinaryHeap<Reverse<(Time, usize)>> =
        (0..cfg.robots).map(|r| Reverse((Time(0.0), r))).collect();
    let mut free_since = vec![0.0f64; cfg.robots];
    let mut waits = Vec::new();
    let mut decision_ms = Vec::new();
    let mut route_ms = Vec::new();
    let (mut done, mut refusals, mut deadlocks) = (0u64, 0u64, 0u64);
    let (mut goal_held, mut no_route, mut moves, mut requests) = (0u64, 0u64, 0u64, 0u64);
    let mut max_refused: f64 = 0.0;
    let mut motion_until: f64 = 0.0;
    let mut end_s = horizon;
    match mode {
        Mode::Reserved => {
            let mut fm = FleetManager::new(map, cfg.safety, &starts)?;
            let mut give_way = SplitMix(cfg.seed ^ 0x61FE_3A1A);
            let holding: Vec<NodeIx> = (0..map.nodes.len())
                .filter(|&i| map.nodes[i].holding && map.nodes[i].station.is_none())
                .collect();
            // Per robot: loaded, bound for this drop, on a mission that began at this time
            // with this much driving and dwelling so far.
            let mut loaded: Vec<Option<(NodeIx, f64, f64)>> = vec![None; cfg.robots];
            while let Some(Reverse((Time(t), r))) = events.pop() {
                if t >= horizon {
                    continue;
                }
                let dwell = cfg.dwell_s;
                let mut granted = None;
                let t_event = Instant::now();
                let mut ask = |fm: &mut FleetManager<'_>, stops: &[Stop]| {
                    requests += 1;
                    let res = fm.request(r, t, stops);
                    if let Err(e) = &res {
                        refusals += 1;
                        match e {
                            FleetError::GoalHeld { .. } => goal_held += 1,
                            FleetError::Route(_) => no_route += 1,
                            _ => {}
                        }
                    }
                    res.ok()
                };
                if let Some((drop, _, _)) = loaded[r] {
                    granted = ask(
                        &mut fm,
                        &[Stop {
                            node: drop,
                            dwell_s: dwell,
                        }],
                    )
                    .map(|g| (None, g));
                } else {
                    // First the missions whose drop nobody else is bound for (or parked
                    // on): loaded, this robot would wait at the pick otherwise. Then any.
                    'passes: for picky in [cfg.split_legs, false] {
                        for (qi, &(pick, drop)) in queue.iter().enumerate().take(cfg.tries.max(1)) {
                            if picky && fm.parked_on(drop).is_some_and(|by| by != r) {
                                continue;
                            }
                            let mut stops = vec![Stop {
                                node: pick,
                                dwell_s: dwell,
                            }];
                            if !cfg.split_legs {
                                stops.push(Stop {
                                    node: drop,
                                    dwell_s: dwell,
                                });
                            }
                            if let Some(g) = ask(&mut fm, &stops) {
                                granted = Some((Some(qi), g));
                                break 'passes;
                            }
                        }
                        if !picky {
                            break;
                        }
                    }
                }
                let grant = match granted {
                    Some((qi, g)) => {
                        max_refused = max_refused.max(t - free_since[r]);
                        // A new mission (from the queue), or the drop leg of the current one.
                        let finished = match qi {
                            Some(qi) => {
                                let drop = queue.remove(qi).map_or(g.goal(), |m| m.1);
                                queue.push_back(missions.next());
                                let so_far = if cfg.split_legs { g.free_s } else { 0.0 };
                                loaded[r] = Some((drop, free_since[r], so_far));
                                !cfg.split_legs
                            }
                            None => true,
                        };
                        if finished
                            && let Some((_, began, so_far)) = loaded[r].take()
                            && g.finish_s <= horizon
                        {
                            done += 1;
                            waits.push(g.finish_s - began - so_far - g.free_s);
                        }
                        free_since[r] = g.finish_s;
                        Some(g)
                    }
                    None => {
                        max_refused = max_refused.max(t - free_since[r]);
                        if t - motion_until >= cfg.stall_s {
                            deadlocks += 1;
                            break;
                        }
                        // Nothing fits: a robot parked on a station clears it for the others;
                        // one refused for a while moves aside at random (parked robots may box
                        // each other in: someone has to give way).
                        let here = fm.robot_node(r).unwrap_or(starts[r]);
                        let stuck = t - free_since[r] >= cfg.give_way_s;
                        let g = if map.nodes[here].station.is_some() || stuck {
                            let rng = stuck.then_some(&mut give_way);
                            clear_station(&mut fm, map, &holding, r, here, t, rng)
                        } else {
                            None
                        };
                        if g.is_some() {
                            moves += 1;
                        }
                        g
                    }
                };
                decision_ms.push(t_event.elapsed().as_secs_f64() * 1e3);
                let mut next = t + cfg.retry_s;
                if let Some(g) = grant {
                    trajs[r].drives.extend(g.passes.iter().map(|p| Drive {
                        edge: p.edge,
                        enter_s: p.enter_s,
                        exit_s: p.exit_s,
                    }));
                    if let Some(p) = g.passes.last() {
                        motion_until = motion_until.max(p.exit_s);
                    }
                    end_s = end_s.max(g.finish_s);
                    next = g.finish_s;
                }
                events.push(Reverse((Time(next), r)));
            }
        }
        Mode::Ignored => {
            let mut router = if map.nodes.len() > 2000 {
                Router::with_landmarks(map, 8)
            } else {
                Router::new()
            };
            let mut at = starts.clone();
            while let Some(Reverse((Time(t), r))) = events.pop() {
                if t >= horizon {
                    continue;
                }
                let (pick, drop) = queue.pop_front().unwrap_or_else(|| missions.next());
                queue.push_back(missions.next());
                let mut clock = t;
                let mut free = 0.0;
                for goal in [pick, drop] {
                    if at[r] != goal {
                        let t0 = Instant::now();
                        let route = router.route(map, at[r], goal, |_| false);
                        route_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                        let route = route?;
                        for &e in &route.edges {
                            let edge = &map.edges[e];
                            let exit = clock + edge.length_m / edge.speed_mps;
                            trajs[r].drives.push(Drive {
                                edge: e,
                                enter_s: clock,
                                exit_s: exit,
                            });
                            free += exit - clock;
                            clock = exit;
                        }
                        at[r] = goal;
                    }
                    clock += cfg.dwell_s;
                    free += cfg.dwell_s;
                }
                end_s = end_s.max(clock);
                if clock <= horizon {
                    done += 1;
                    waits.push(clock - t - free);
                }
                events.push(Reverse((Time(clock), r)));
            }
        }
    }
    let conflicts = check(map, &cfg.safety, &trajs, end_s);
    let mean_wait_s = if waits.is_empty() {
        0.0
    } else {
        waits.iter().sum::<f64>() / waits.len() as f64
    };
    let decisions = decision_ms.len() as u64;
    let decision_max_ms = decision_ms.iter().copied().fold(0.0, f64::max);
    let report = SimReport {
        mode,
        robots: cfg.robots,
        hours: cfg.hours,
        missions: done,
        missions_per_hour: done as f64 / cfg.hours.max(1e-9),
        mean_wait_s,
        p99_wait_s: percentile(&mut waits, 99.0),
        conflicts,
        deadlocks,
        decisions,
        requests,
        refusals,
        refused_goal_held: goal_held,
        refused_no_route: no_route,
        clearing_moves: moves,
        max_refused_s: max_refused,
        decision_p50_ms: percentile(&mut decision_ms, 50.0),
        decision_p99_ms: percentile(&mut decision_ms, 99.0),
        decision_max_ms,
        route_p50_ms: percentile(&mut route_ms, 50.0),
        route_p99_ms: percentile(&mut route_ms, 99.0),
    };
    Ok(SimOutcome {
        report,
        trajectories: trajs,
    })
}

/// An event time, ordered totally.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Time(f64);

impl Eq for Time {}
impl PartialOrd for Time {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Time {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}
