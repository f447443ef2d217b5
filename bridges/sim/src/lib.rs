//! The simulator as dataflow nodes.
//!
//! - [`SimBridge`] (`sim_bridge`): owns a [`sim::World`]; each tick it applies the latest drive
//!   command (or zero, when none is fresh within its watchdog period), steps the world by one
//!   period, and publishes the localized pose, the wheel odometry and, when due, a lidar scan. It
//!   holds the ground truth and ends the run with the simulator's [`sim::Report`]. In the
//!   in-process executor it is the lockstep clock.
//! - [`MissionSource`] (`mission_source`): the corridor, goal and cruise speed of a scenario file,
//!   as a [`msgs::Mission`] — what the road-network planner will send later instead. It knows only
//!   the scenario's mission, never the simulator's ground truth.
#![warn(missing_docs)]

use std::sync::{Arc, Mutex};

mod parked;
pub mod shared;
pub use parked::parked_scenario;

use flow::{
    Finish, In, NodeContext, OpError, Operator, OperatorSpec, Out, Outputs, Port, Registry,
};
use forklift::bridge::{
    CMD, ESTIMATE, ESTOP, FORKS, FORKS_CMD, ODOM, PATH, POSE, SAFETY, SCAN, STATE,
};
use msgs::{DriveCmd, Frame, Header, LaserScan, MsgKind, MsgRef, Twist2, zeroed_box};
use serde::Deserialize;
use sim::{Scenario, World};

/// Ports of the `sim_bridge` operator: every bridge's ([`forklift::bridge`]), the forks' state
/// and load out once a tick.
pub const SIM_BRIDGE: OperatorSpec = OperatorSpec {
    name: "sim_bridge",
    summary: "simulated forklift: localized pose, odometry and scans out, drive commands in; the clock",
    inputs: forklift::bridge::INPUTS,
    outputs: forklift::bridge::OUTPUTS,
};

/// Ports of the `mission_source` operator.
pub const MISSION_SOURCE: OperatorSpec = OperatorSpec {
    name: "mission_source",
    summary: "the corridor and goal of a scenario file, as a mission",
    inputs: &[Port::optional("pose", MsgKind::Odometry)],
    outputs: &[Port::required("mission", MsgKind::Mission)],
};

/// The mission source's input: the pose it stamps the mission by.
const SOURCE_POSE: In = MISSION_SOURCE.input_id("pose");
/// The mission source's output.
const MISSION: Out = MISSION_SOURCE.output_id("mission");

/// Registers both operators.
pub fn register(r: &mut Registry) {
    r.register_io(SIM_BRIDGE, build_bridge, check_bridge);
    r.register(MISSION_SOURCE, build_mission);
}

/// Parameters of `sim_bridge`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeParams {
    /// The scenario file, relative to the dataflow file (`forkflow sim` gives its own instead).
    #[serde(default)]
    pub scenario: Option<String>,
    /// Control period: how far the world advances per tick, ms. Default 50 (20 Hz).
    #[serde(default = "default_period_ms")]
    pub period_ms: u64,
    /// No fresh command within this long → zero velocity, ms. Default 200.
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: u64,
    /// Under a fleet manager: the run ends at the scenario's time limit, not at its goal (the
    /// forklift's missions come from the manager). Default false.
    #[serde(default)]
    pub fleet: bool,
    /// Under a fleet: start parked at this parking place of the scenario's map (a dead-end
    /// holding point or charger), facing its dead end as it drove in, instead of the scenario's
    /// start; the sensors are seeded by the place's number, as in `forkflow sim --fleet`.
    #[serde(default)]
    pub home: Option<String>,
    /// The scenario's time limit in place of the file's, s.
    #[serde(default)]
    pub time_limit_s: Option<f64>,
    /// Share the simulated world with the other simulated forklifts through the zenoh router at
    /// this endpoint (the fleet manager's, `forkflow fleet`'s `--listen`): each one's lidar sees
    /// the others, and touching one is a collision. Simulation only (see [`shared`]).
    #[serde(default)]
    pub shared_world: Option<String>,
}

fn default_period_ms() -> u64 {
    50
}
fn default_watchdog_ms() -> u64 {
    200
}

/// Parameters of `mission_source`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionParams {
    /// The scenario file, relative to the dataflow file (`forkflow sim` gives its own instead).
    #[serde(default)]
    pub scenario: Option<String>,
    /// Re-send the mission this often, s (for late joiners; the id stays the same). Default 1.
    #[serde(default = "default_repeat_s")]
    pub repeat_s: f64,
}

fn default_repeat_s() -> f64 {
    1.0
}

fn load_scenario(ctx: &NodeContext<'_>, path: &str) -> Result<Scenario, flow::Diagnostic> {
    let full = ctx.resolve_path(path);
    Scenario::load(&full).map_err(|e| {
        let first = e.0.into_iter().next();
        match first {
            Some(d) => d,
            None => ctx.error(format!(
                "node `{}`: scenario {} could not be read",
                ctx.id(),
                full.display()
            )),
        }
    })
}

fn build_bridge(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let (mut bridge, p) = prepare_bridge(ctx)?;
    if let Some(endpoint) = &p.shared_world {
        let world = runtime::security::node_tls(ctx.dataflow, ctx.node)
            .and_then(|tls| shared::SharedWorld::open(ctx.dataflow.robot(), endpoint, tls))
            .map_err(|e| {
                ctx.error(format!(
                    "node `{}`: shared world at {endpoint}: {e}",
                    ctx.id()
                ))
            })?;
        bridge.seat = Some(Seat::Shared(world));
        bridge.post();
        bridge.ends_at_goal = false;
    }
    Ok(Box::new(bridge))
}

/// The bridge tried as [`build_bridge`] builds it, without joining a shared world: its
/// endpoint is checked instead (what `forkflow check` runs).
fn check_bridge(ctx: &NodeContext<'_>) -> Result<(), flow::Diagnostic> {
    let (_, p) = prepare_bridge(ctx)?;
    match &p.shared_world {
        Some(endpoint) => shared::check_endpoint(
            endpoint,
            runtime::security::node_tls_unmade(ctx.dataflow, ctx.node),
        )
        .map_err(|e| {
            ctx.error(format!(
                "node `{}`: shared world at {endpoint}: {e}",
                ctx.id()
            ))
        }),
        None => Ok(()),
    }
}

/// The bridge of a node's parameters, on its own (not yet in a shared world), and the
/// parameters.
fn prepare_bridge(ctx: &NodeContext<'_>) -> Result<(SimBridge, BridgeParams), flow::Diagnostic> {
    let p: BridgeParams = ctx.params()?;
    if p.period_ms == 0 || p.watchdog_ms == 0 {
        return Err(ctx.error(format!(
            "node `{}`: period_ms and watchdog_ms must be positive",
            ctx.id()
        )));
    }
    let Some(path) = &p.scenario else {
        return Err(ctx.error(format!(
            "node `{}`: `params: {{ scenario: <file> }}` is needed to run the simulated forklift",
            ctx.id()
        )));
    };
    let mut scenario = load_scenario(ctx, path)?;
    if let Some(t) = p.time_limit_s {
        if !(t.is_finite() && t > 0.0) {
            return Err(ctx.error(format!(
                "node `{}`: time_limit_s must be positive",
                ctx.id()
            )));
        }
        scenario.time_limit_s = t;
    }
    if let Some(home) = &p.home {
        scenario = parked_at(ctx, &scenario, home)?;
    }
    let mut bridge = SimBridge::new(&scenario, p.period_ms, p.watchdog_ms);
    bridge.ends_at_goal = !p.fleet;
    Ok((bridge, p))
}

/// `scenario`'s world with the forklift parked at parking place `home` of its map.
fn parked_at(
    ctx: &NodeContext<'_>,
    scenario: &Scenario,
    home: &str,
) -> Result<Scenario, flow::Diagnostic> {
    let first = |e: flow::Diagnostics, what: &str| match e.0.into_iter().next() {
        Some(d) => d,
        None => ctx.error(format!("node `{}`: {what}", ctx.id())),
    };
    let Some(r) = &scenario.route else {
        return Err(ctx.error(format!(
            "node `{}`: `home` needs a scenario on a road map (`map:`)",
            ctx.id()
        )));
    };
    let map = roadmap::RoadMap::load(&r.map).map_err(|e| first(e, "the map could not be read"))?;
    let places = map.parking_places();
    let at = map
        .find(home)
        .ok()
        .and_then(|n| places.iter().position(|&p| p == n));
    let Some(k) = at else {
        let names: Vec<String> = places.iter().map(|&n| map.nodes[n].label()).collect();
        return Err(ctx.error(format!(
            "node `{}`: home `{home}` is not a parking place of {} (parking places: {})",
            ctx.id(),
            r.map.display(),
            names.join(", ")
        )));
    };
    parked_scenario(
        &r.map,
        &map,
        places[k],
        ctx.dataflow.robot(),
        k,
        scenario.time_limit_s,
    )
    .map_err(|e| first(e, "the parked scenario could not be made"))
}

fn build_mission(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    let p: MissionParams = ctx.params()?;
    if !p.repeat_s.is_finite() || p.repeat_s <= 0.0 {
        return Err(ctx.error(format!("node `{}`: repeat_s must be positive", ctx.id())));
    }
    let Some(path) = &p.scenario else {
        return Err(ctx.error(format!(
            "node `{}`: `params: {{ scenario: <file> }}` is needed",
            ctx.id()
        )));
    };
    let scenario = load_scenario(ctx, path)?;
    Ok(Box::new(MissionSource::new(&scenario, p.repeat_s)))
}

/// Where a finished bridge leaves its world, for pictures and traces after the run.
pub type WorldSlot = Arc<Mutex<Option<World>>>;

/// Leaves a copy of `world` in `slot`, if there is one.
pub fn hand_over(world: &World, slot: Option<&WorldSlot>) {
    if let Some(slot) = slot
        && let Ok(mut s) = slot.lock()
    {
        *s = Some(world.clone());
    }
}

/// Ends the run with the world's judgement (the simulator's report), leaving the world in
/// `slot`: what every bridge that owns a simulated world does when the world says it is done.
pub fn finish_run(
    world: &World,
    slot: Option<&WorldSlot>,
    out: &mut Outputs,
) -> Result<(), OpError> {
    finish_with(world.report(0.0), world, slot, out)
}

/// Ends the run with `report` (the world's, judged by the caller), leaving the world in `slot`.
fn finish_with(
    report: sim::Report,
    world: &World,
    slot: Option<&WorldSlot>,
    out: &mut Outputs,
) -> Result<(), OpError> {
    hand_over(world, slot);
    out.finish(Finish {
        success: report.success,
        reason: report.reason.clone(),
        report: Some(Box::new(report)),
    });
    Ok(())
}

/// Records what the stack says that a simulated world keeps for its judgement and its picture:
/// the FSM's state (time and distance in Avoid), the planner's paths and the safety layer's
/// counts, as they come on a bridge's `state`, `path` and `safety` inputs. `false` for any other
/// message.
pub fn observe(world: &mut World, msg: MsgRef<'_>) -> bool {
    match msg {
        MsgRef::FsmState(s) => world.set_nav_state(s.state, s.cause.as_str()),
        MsgRef::Safety(s) => world.set_safety_counts(s.stops, s.caps),
        MsgRef::Odometry(e) => world.note_estimate(e.header.stamp_ns, e.pose),
        MsgRef::Path(p) => {
            if !p.points.is_empty() {
                world.push_path(&p.points);
            }
        }
        _ => return false,
    }
    true
}

/// The simulated forklift as an operator.
pub struct SimBridge {
    world: World,
    period_s: f64,
    /// Takes the drive commands and says whether the latest is fresh, by the world's clock;
    /// above real time, whether the world's step waits for the stack's answer to its scan.
    gate: forklift::bridge::CommandGate,
    cmd: Option<DriveCmd>,
    started: bool,
    done: bool,
    scan: Box<LaserScan>,
    slot: Option<WorldSlot>,
    seat: Option<Seat>,
    /// The run ends once the world reaches the scenario's goal (else at its time limit).
    ends_at_goal: bool,
    /// Ticks on which the watchdog zeroed the command.
    pub watchdog_trips: u64,
    /// In a shared world: the closest another forklift's footprint came to this one's, m
    /// (ground truth, every tick; 0: touched); infinite while none was seen.
    pub closest_forklift_m: f64,
    /// The forks' height, m, and whether they are told up: they travel at
    /// [`forklift::forks::SPEED_MPS`]; the world takes its bin at the carrying height and sets
    /// it down at the bottom.
    fork_height_m: f64,
    forks_up: bool,
}

/// Where the forklifts of a fleet sharing one world post their footprints, one place each.
pub type Board = Arc<Mutex<Vec<Option<sim::geom::Rect>>>>;

/// A bridge's place in a world shared with other forklifts.
enum Seat {
    /// On a [`Board`] in memory (the in-process fleet), at this index.
    Board(Board, usize),
    /// Over zenoh (a fleet as processes).
    Shared(shared::SharedWorld),
}

impl SimBridge {
    /// A bridge on a fresh world of `scenario`.
    pub fn new(scenario: &Scenario, period_ms: u64, watchdog_ms: u64) -> Self {
        let world = World::new(scenario);
        let (lifted, _) = world.forks();
        Self {
            fork_height_m: if lifted {
                forklift::forks::CARRY_HEIGHT_M
            } else {
                0.0
            },
            forks_up: lifted,
            world,
            period_s: period_ms as f64 * 1e-3,
            gate: forklift::bridge::CommandGate::new(watchdog_ms * 1_000_000),
            cmd: None,
            started: false,
            done: false,
            scan: zeroed_box(),
            slot: None,
            seat: None,
            ends_at_goal: true,
            watchdog_trips: 0,
            closest_forklift_m: f64::INFINITY,
        }
    }

    /// One forklift of a fleet in a shared world: before each step it sees the others'
    /// footprints on `board` (obstacles to its lidar and to its footprint), after it posts its
    /// own at `index`. The run is the fleet's: reaching the scenario's goal does not end it (its time
    /// limit does).
    pub fn in_fleet(mut self, board: Board, index: usize) -> Self {
        self.seat = Some(Seat::Board(board, index));
        self.post();
        self.ends_at_goal = false;
        self
    }

    /// Puts this forklift's footprint where the others see it.
    fn post(&self) {
        match &self.seat {
            Some(Seat::Board(board, index)) => {
                if let Ok(mut b) = board.lock() {
                    if b.len() <= *index {
                        b.resize(index + 1, None);
                    }
                    b[*index] = Some(self.world.footprint());
                }
            }
            Some(Seat::Shared(w)) => w.post(&self.world.footprint(), self.world.time_ns()),
            None => {}
        }
    }

    /// The other forklifts' footprints, as last posted.
    fn others(&self) -> Option<Vec<sim::geom::Rect>> {
        match &self.seat {
            Some(Seat::Board(board, index)) => board.lock().ok().map(|b| {
                b.iter()
                    .enumerate()
                    .filter(|(i, _)| i != index)
                    .filter_map(|(_, r)| *r)
                    .collect()
            }),
            Some(Seat::Shared(w)) => Some(w.others()),
            None => None,
        }
    }

    /// Leaves the world in `slot` when the run ends.
    pub fn with_slot(mut self, slot: WorldSlot) -> Self {
        self.slot = Some(slot);
        self
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    fn publish(&mut self, out: &mut Outputs) {
        let pose = self.world.localization();
        let (lifted, loaded) = self.world.forks();
        out.send(
            FORKS,
            msgs::Forks {
                header: pose.header,
                lifted: lifted.into(),
                loaded: loaded.into(),
            },
        );
        let (engaged, reset) = self.world.emergency_stop();
        out.send(
            ESTOP,
            msgs::EmergencyStop {
                header: Header::new(pose.header.stamp_ns, pose.header.seq, Frame::Base),
                engaged: engaged.into(),
                reset: reset.into(),
            },
        );
        out.send(POSE, pose);
        out.send(ODOM, self.world.odometry());
        if self.world.scan_due() {
            self.world.fill_scan(&mut self.scan);
            self.gate.pacer().asked(self.scan.header.stamp_ns);
            out.send(SCAN, msgs::boxed_copy(&*self.scan));
        }
    }

    /// One period of the forks' travel toward where they are told; the world's forks (and its
    /// bin) go up at the carrying height and down at the bottom.
    fn move_forks(&mut self) {
        use forklift::forks::{CARRY_HEIGHT_M, SPEED_MPS};
        let target = if self.forks_up { CARRY_HEIGHT_M } else { 0.0 };
        let step = SPEED_MPS * self.period_s;
        let gap = target - self.fork_height_m;
        self.fork_height_m = if gap.abs() <= step {
            target
        } else {
            self.fork_height_m + step.copysign(gap)
        };
        let (lifted, _) = self.world.forks();
        if !lifted && self.fork_height_m >= CARRY_HEIGHT_M {
            self.world.set_forks(true);
        } else if lifted && self.fork_height_m <= 0.0 {
            self.world.set_forks(false);
        }
    }

    /// The world time the other forklifts of a shared world should have reached before this one
    /// steps: a tick behind its own.
    fn others_due_ns(&self) -> u64 {
        self.world
            .time_ns()
            .saturating_sub((self.period_s * 1e9).round() as u64)
    }

    /// The command to apply now: the latest taken, if fresh by the world's clock
    /// ([`forklift::bridge::CommandGate`]); else zero (the watchdog).
    fn command(&mut self) -> Twist2 {
        let now = self.world.time_ns();
        match self.cmd {
            Some(c) if self.gate.fresh(now) => {
                self.world.command_fresh();
                Twist2 {
                    v: c.v_mps,
                    omega: c.omega_rps,
                }
            }
            Some(c) => {
                self.watchdog_trips += 1;
                self.world.watchdog_tripped(c.header.stamp_ns);
                Twist2::default()
            }
            None => Twist2::default(),
        }
    }
}

impl Operator for SimBridge {
    /// Ticks its watchdog zeroed a stale command count as safety stops; commands it refused
    /// (stamped in the future, or before the last one) as rejected.
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            stops: self.watchdog_trips,
            rejected: self.gate.refused(),
            ..flow::Counters::default()
        }
    }

    /// Above real time, the step after a scan waits for the command that answers it
    /// ([`forklift::bridge::Pacer`]).
    /// In a world shared over zenoh, also while another forklift that keeps moving is more
    /// than a tick behind this one ([`shared::SharedWorld::lagging`]), for as long.
    fn awaiting(&self) -> Option<std::time::Duration> {
        if self.done {
            return None;
        }
        self.gate.awaiting().or_else(|| match &self.seat {
            Some(Seat::Shared(w)) if w.lagging(self.others_due_ns()) => {
                Some(self.gate.pacing_bound())
            }
            _ => None,
        })
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (CMD, MsgRef::DriveCmd(c)) => {
                // A refused command is dropped and counted; the last one taken ages on.
                if self
                    .gate
                    .offer(c.header.stamp_ns, self.world.time_ns())
                    .is_ok()
                {
                    self.cmd = Some(*c);
                }
            }
            (FORKS_CMD, MsgRef::Forks(f)) => self.forks_up = f.lifted == 1,
            (STATE | PATH | SAFETY | ESTIMATE, m) if observe(&mut self.world, m) => {}
            (_, m) => return Err(SIM_BRIDGE.unexpected(input, m)),
        }
        Ok(())
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if self.done {
            return Ok(());
        }
        if let Some(others) = self.others() {
            self.world.set_others(&others);
        }
        if self.started {
            self.gate.pacer().stepping();
            if let Some(Seat::Shared(w)) = &self.seat {
                w.stepping(self.others_due_ns());
            }
            let cmd = self.command();
            self.world.step(self.period_s, cmd);
            self.move_forks();
        }
        self.post();
        if let Some(others) = self.others() {
            let me = self.world.footprint();
            for o in &others {
                self.closest_forklift_m = self.closest_forklift_m.min(me.dist_to_rect(o));
            }
        }
        self.started = true;
        self.publish(out);
        let over = if self.ends_at_goal {
            self.world.finished().is_some()
        } else {
            self.world.time_s() >= self.world.scenario().time_limit_s
        };
        if over {
            self.done = true;
            if self.ends_at_goal {
                finish_run(&self.world, self.slot.as_ref(), out)?;
            } else {
                // Under a fleet manager the goal is not the forklift's to reach: the run is judged
                // by what it touched, and says what it carried.
                let mut r = self.world.report(0.0);
                r.success = r.collisions == 0 && r.corridor_violations == 0;
                r.reason = format!(
                    "under a fleet manager: {} bin(s) picked up, {} delivered; {} collision steps, {} corridor violations",
                    r.pickups, r.deliveries, r.collisions, r.corridor_violations
                );
                if let Some(Seat::Shared(w)) = &self.seat {
                    r.forklifts_seen = Some(w.seen());
                    r.world_messages_refused = Some(w.refused());
                }
                if self.seat.is_some() && self.closest_forklift_m.is_finite() {
                    r.closest_forklift_m = Some(self.closest_forklift_m);
                }
                finish_with(r, &self.world, self.slot.as_ref(), out)?;
            }
        }
        Ok(())
    }

    fn on_stop(&mut self, _out: &mut Outputs) {
        // Safety's last word: whatever comes, the drive is commanded to zero.
        self.cmd = None;
        if !self.done {
            hand_over(&self.world, self.slot.as_ref());
        }
    }
}

/// The scenario's mission as an operator.
pub struct MissionSource {
    mission: msgs::Mission,
    repeat_ns: u64,
    last_sent_ns: Option<u64>,
    seq: u64,
    has_pose_input: bool,
}

impl MissionSource {
    /// The mission of `scenario`, re-sent every `repeat_s`.
    pub fn new(scenario: &Scenario, repeat_s: f64) -> Self {
        Self {
            mission: scenario.mission(Header::new(0, 0, Frame::Map)),
            repeat_ns: (repeat_s * 1e9) as u64,
            last_sent_ns: None,
            seq: 0,
            has_pose_input: false,
        }
    }

    fn send_at(&mut self, stamp_ns: u64, out: &mut Outputs) {
        let due = match self.last_sent_ns {
            None => true,
            Some(t) => stamp_ns.saturating_sub(t) >= self.repeat_ns,
        };
        if due {
            let mut m = self.mission;
            m.header = Header::new(stamp_ns, self.seq, Frame::Map);
            self.seq += 1;
            self.last_sent_ns = Some(stamp_ns);
            out.send(MISSION, m);
        }
    }
}

impl Operator for MissionSource {
    fn on_input(&mut self, input: In, msg: MsgRef<'_>, out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (SOURCE_POSE, MsgRef::Odometry(o)) => {
                self.has_pose_input = true;
                self.send_at(o.header.stamp_ns, out);
            }
            (_, m) => return Err(MISSION_SOURCE.unexpected(input, m)),
        }
        Ok(())
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        // Without a pose to stamp it by, the mission goes out once, at time 0.
        if !self.has_pose_input && self.last_sent_ns.is_none() {
            self.send_at(0, out);
        }
        Ok(())
    }
}
