//! The fleet manager's side of a fleet at work: each forklift's missions asked for in turn,
//! granted ([`FleetManager`]), carried out in order ([`Exec`]), its orders kept up to date from
//! its progress, its waits recorded. One step per control period, whatever carries the orders
//! and the progress (a shared exchange in process, messages over zenoh between machines).

use roadmap::orders::{Orders, Progress, Task};
use roadmap::{NodeIx, RoadMap};

use crate::{Exec, FleetError, FleetManager, Safety, Stop};

/// A docking, fork and undocking at a station, as the fleet manager plans it, s.
pub const STATION_DWELL_S: f64 = 20.0;
/// A forklift counts as waiting once within this of its limit, m.
const AT_LIMIT_M: f64 = 0.3;
/// A refused request is asked again this much later, s.
const RETRY_S: f64 = 1.0;

/// A forklift standing at the end of what it was granted.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Wait {
    /// Where: `at <node>` (a waiting point), `before <node>` (the stop line of an intersection
    /// it may not enter yet), or `behind a forklift` (keeping the gap in a corridor).
    pub at: String,
    /// The forklift whose hold it waited for, when one.
    pub for_robot: Option<String>,
    /// From, s.
    pub from_s: f64,
    /// How long, s.
    pub wait_s: f64,
}

impl std::fmt::Display for Wait {
    /// `12.5 s before store_x for forklift-2`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.1} s {}", self.wait_s, self.at)?;
        if let Some(o) = &self.for_robot {
            write!(f, " for {o}")?;
        }
        Ok(())
    }
}

/// Where arc length `s` is on a path (`nodes` at `arcs`), in words.
fn place(map: &RoadMap, nodes: &[NodeIx], arcs: &[f64], s: f64, radius_m: f64) -> String {
    let near = |a: f64| (a - s).abs() < 0.05;
    if let Some(i) = arcs.iter().position(|&a| near(a)) {
        return format!("at {}", map.nodes[nodes[i]].label());
    }
    if let Some(i) = arcs.iter().position(|&a| near(a - radius_m)) {
        return format!("before {}", map.nodes[nodes[i]].label());
    }
    "behind a forklift".into()
}

/// How far a forklift's progress may be past the farthest limit granted, or short of its path's
/// end when it says it is done, m: it stops at its limit within its goal tolerance.
pub const PROGRESS_SLACK_M: f64 = 0.5;

/// `missions` random missions (pick station, drop station) for each of `forklifts`, drawn with
/// `seed`; refused when the map has no pick or no drop station.
pub fn random_missions(
    map: &RoadMap,
    forklifts: usize,
    missions: usize,
    seed: u64,
) -> Result<Vec<Vec<(NodeIx, NodeIx)>>, String> {
    let picks = map.stations(roadmap::StationKind::Pick);
    let drops = map.stations(roadmap::StationKind::Drop);
    if missions > 0 && (picks.is_empty() || drops.is_empty()) {
        return Err("missions need a pick and a drop station on the map".into());
    }
    let mut rng = roadmap::generate::SplitMix(seed);
    Ok((0..forklifts)
        .map(|_| {
            (0..missions)
                .map(|_| (picks[rng.below(picks.len())], drops[rng.below(drops.len())]))
                .collect()
        })
        .collect())
}

/// One forklift, as the dispatcher sees it.
#[derive(Debug, Clone)]
pub struct Forklift {
    /// Its id.
    pub id: String,
    /// Its parking place: every mission ends there.
    pub home: NodeIx,
    /// Missions given.
    pub missions: usize,
    /// Missions done.
    pub done: usize,
    /// Its orders now (grant 0: none yet).
    pub orders: Orders,
    /// The current grant's path length, m.
    pub path_m: f64,
    /// How far along it the forklift has said it is, m.
    pub along_m: f64,
    /// The farthest limit granted on the current grant, m: no truthful forklift is beyond it.
    pub granted_m: f64,
    /// Progress reports refused as impossible (see [`Dispatcher::step`]).
    pub refused_progress: u64,
    /// Its waits, in order (each of a second or more).
    pub waits: Vec<Wait>,
    /// Missions still to ask for: (pick, drop), the next one last.
    todo: Vec<(NodeIx, NodeIx)>,
    busy: bool,
    waiting: bool,
    next_request_s: f64,
}

impl Forklift {
    /// Waited in all, s.
    pub fn waited_s(&self) -> f64 {
        self.waits.iter().map(|w| w.wait_s).sum()
    }
}

/// The dispatcher: the manager, the executor and the forklifts.
pub struct Dispatcher<'m> {
    map: &'m RoadMap,
    safety: Safety,
    manager: FleetManager<'m>,
    exec: Exec,
    forklifts: Vec<Forklift>,
    grants: u64,
    last_move_s: f64,
}

impl<'m> Dispatcher<'m> {
    /// Forklifts `ids` parked at `homes` (one each, distinct), each with its `missions` (pick,
    /// drop) to do in order.
    pub fn new(
        map: &'m RoadMap,
        safety: Safety,
        ids: &[String],
        homes: &[NodeIx],
        missions: Vec<Vec<(NodeIx, NodeIx)>>,
    ) -> Result<Self, FleetError> {
        let manager = FleetManager::new(map, safety, homes)?;
        let forklifts = ids
            .iter()
            .zip(homes)
            .zip(missions)
            .map(|((id, &home), mut m)| {
                m.reverse();
                Forklift {
                    id: id.clone(),
                    home,
                    missions: m.len(),
                    done: 0,
                    orders: Orders::default(),
                    path_m: 0.0,
                    along_m: 0.0,
                    granted_m: 0.0,
                    refused_progress: 0,
                    waits: Vec::new(),
                    todo: m,
                    busy: false,
                    waiting: false,
                    next_request_s: 0.0,
                }
            })
            .collect();
        Ok(Self {
            map,
            safety,
            manager,
            exec: Exec::new(map, safety, homes.len()),
            forklifts,
            grants: 0,
            last_move_s: 0.0,
        })
    }

    /// The forklifts.
    pub fn forklifts(&self) -> &[Forklift] {
        &self.forklifts
    }

    /// Whether some forklift has work left.
    pub fn working(&self) -> bool {
        self.forklifts.iter().any(|f| f.busy || !f.todo.is_empty())
    }

    /// When a forklift last moved on (or finished a mission), s.
    pub fn last_move_s(&self) -> f64 {
        self.last_move_s
    }

    /// Who waits for whom, in words (for a stall report).
    pub fn waits_now(&self) -> String {
        self.forklifts
            .iter()
            .enumerate()
            .filter(|(_, f)| f.busy)
            .map(|(r, f)| match self.exec.waiting_for(r) {
                Some(o) => format!("{} waits for {}", f.id, self.forklifts[o].id),
                None => format!("{} is not waiting for anyone", f.id),
            })
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// One step at `now` (s) with each forklift's latest progress (`None`: nothing heard):
    /// progress lets go what was passed, free forklifts ask for their next mission, every
    /// forklift's orders get the limit it may drive to now. What happened, in words, for a log.
    ///
    /// Progress comes from the network and lets go of reservations: one that cannot be true — a
    /// distance not finite or negative, beyond the farthest limit granted (with
    /// [`PROGRESS_SLACK_M`]), or "done" short of the path's end — is refused, counted
    /// ([`Forklift::refused_progress`]) and logged, and lets go of nothing.
    pub fn step(&mut self, now: f64, progress: &[Option<Progress>]) -> Vec<String> {
        let mut log = Vec::new();
        for r in 0..self.forklifts.len() {
            let heard = progress.get(r).cloned().flatten();
            self.take_progress(r, now, heard, &mut log);
            self.ask(r, now, &mut log);
            let f = &mut self.forklifts[r];
            if f.busy
                && let Some(limit) = self.exec.limit_m(r)
            {
                f.orders.limit_m = limit;
                f.granted_m = f.granted_m.max(limit);
            }
            // What it has begun to use counts from now: no later plan slips in before it.
            for (robot, res) in self.exec.taken() {
                self.manager.pin(robot, res, now);
            }
            self.watch_wait(r, now, &mut log);
        }
        log
    }

    fn take_progress(&mut self, r: usize, now: f64, p: Option<Progress>, log: &mut Vec<String>) {
        let f = &mut self.forklifts[r];
        let Some(p) = p.filter(|p| f.busy && p.grant == f.orders.grant) else {
            return;
        };
        let why = if !(p.along_m.is_finite() && p.along_m >= 0.0) {
            Some(format!("{} m along", p.along_m))
        } else if p.along_m > f.granted_m + PROGRESS_SLACK_M {
            Some(format!(
                "{:.2} m along, beyond the {:.2} m granted",
                p.along_m, f.granted_m
            ))
        } else if p.done && p.along_m < f.path_m - PROGRESS_SLACK_M {
            Some(format!(
                "done at {:.2} m of a {:.2} m path",
                p.along_m, f.path_m
            ))
        } else {
            None
        };
        if let Some(why) = why {
            f.refused_progress += 1;
            // The first, then every hundredth: a forklift that keeps saying it fills no log.
            if f.refused_progress % 100 == 1 {
                log.push(format!(
                    "{}: progress refused ({why}; grant {}), {} so far",
                    f.id, p.grant, f.refused_progress
                ));
            }
            return;
        }
        if p.along_m > f.along_m + 0.01 {
            f.along_m = p.along_m;
            self.last_move_s = now;
        }
        self.exec.progress(r, p.along_m);
        if p.done {
            f.busy = false;
            f.done += 1;
            self.last_move_s = now;
            log.push(format!("{} mission {} done at {now:.1} s", f.id, f.done));
        }
    }

    fn ask(&mut self, r: usize, now: f64, log: &mut Vec<String>) {
        let map = self.map;
        let f = &mut self.forklifts[r];
        let Some(&(pick, drop)) = f.todo.last().filter(|_| !f.busy && now >= f.next_request_s)
        else {
            return;
        };
        let stops = [
            Stop {
                node: pick,
                dwell_s: STATION_DWELL_S,
            },
            Stop {
                node: drop,
                dwell_s: STATION_DWELL_S,
            },
            Stop {
                node: f.home,
                dwell_s: 0.0,
            },
        ];
        let g = match self.manager.request(r, now, &stops) {
            Ok(g) => g,
            Err(_) => {
                f.next_request_s = now + RETRY_S;
                return;
            }
        };
        f.todo.pop();
        self.exec.start(map, &g);
        self.grants += 1;
        f.busy = true;
        f.along_m = 0.0;
        f.granted_m = 0.0;
        f.path_m = g.passes.iter().map(|p| map.edges[p.edge].length_m).sum();
        let ip = g.nodes.iter().position(|&n| n == pick);
        let id = ip.and_then(|i| {
            g.nodes
                .iter()
                .skip(i)
                .position(|&n| n == drop)
                .map(|j| i + j)
        });
        let tasks = match (ip, id) {
            (Some(i), Some(j)) => vec![(i, Task::Pick), (j, Task::Drop)],
            _ => Vec::new(),
        };
        f.orders = Orders {
            grant: self.grants,
            nodes: g.nodes.clone(),
            edges: g.passes.iter().map(|p| p.edge).collect(),
            tasks,
            limit_m: 0.0,
        };
        log.push(format!(
            "{} granted {} → {} → home at {now:.1} s (timetable {:.1} s, {:.1} s of it waiting)",
            f.id,
            map.nodes[pick].label(),
            map.nodes[drop].label(),
            g.finish_s - g.request_s,
            g.wait_s()
        ));
    }

    /// Standing at the end of what it was granted: a wait, while it lasts.
    fn watch_wait(&mut self, r: usize, now: f64, log: &mut Vec<String>) {
        let f = &self.forklifts[r];
        let limit = f.orders.limit_m;
        let waiting = f.busy && limit < f.path_m - 0.01 && f.along_m >= limit - AT_LIMIT_M;
        if waiting && !f.waiting {
            let at = self.exec.path(r).map_or_else(String::new, |(nodes, arcs)| {
                place(self.map, nodes, arcs, limit, self.safety.node_radius_m)
            });
            let for_robot = self
                .exec
                .waiting_for(r)
                .map(|o| self.forklifts[o].id.clone());
            self.forklifts[r].waits.push(Wait {
                at,
                for_robot,
                from_s: now,
                wait_s: 0.0,
            });
        }
        let f = &mut self.forklifts[r];
        if let Some(w) = f.waits.last_mut().filter(|_| f.waiting) {
            w.wait_s = now - w.from_s;
            if !waiting {
                if w.wait_s >= 1.0 {
                    log.push(format!("{} waited {w}", f.id));
                } else {
                    f.waits.pop();
                }
            }
        }
        f.waiting = waiting;
    }
}
