//! The `can_bridge` operator: the forklift's drive over CAN as a dataflow node.
//!
//! Each tick it turns the latest drive command (v, ω) into wheel setpoints and sends one sealed
//! `DriveCommand` frame (counter and CRC), then reads every frame that arrived into odometry and
//! the drive's status, and publishes the pose, the odometry and, when due, a scan.
//!
//! Safety is its last word. The command sent is zero, with the enable bit clear, whenever its
//! [`Supervisor`] says so (no fresh command within `watchdog_ms`, an emergency stop or a fault,
//! bus-off or error frames, a silent drive: see [`crate::supervisor`]).
//!
//! Each tick stopped is counted by its reason, and the current and last reasons are kept
//! ([`BridgeStats`]). A received frame with the wrong length, a bad checksum or a counter that
//! did not advance is dropped and counted, and never used.
//!
//! The forks: a `forks` message (lift or lower) makes it send `ForkCommand` frames each tick —
//! up to [`forks::CARRY_HEIGHT_M`], or down to the bottom, then hold — and each `ForkStatus` it reads
//! goes out as a `forks` message (up, and loaded by the load sensor).
//!
//! What is on the other side of the bus besides the drive is a [`Plant`]. On SocketCAN
//! (`bus: socketcan`, a real truck) there is none ([`Truck`]): the bridge is the clock, a tick is
//! one period, and it publishes its wheel odometry as the pose and no scan. On the virtual bus
//! (`bus: virtual`, the rehearsal) the plant is a simulated drive controller owning the scenario's
//! world — built by the `can-rehearsal` crate, which registers this operator with it, so that this
//! crate never links the simulator.

use std::sync::{Arc, Mutex};

use flow::{In, NodeContext, OpError, Operator, OperatorSpec, Outputs, Registry};
use forklift::bridge::{CMD, ESTIMATE, ESTOP, FORKS, FORKS_CMD, ODOM, PATH, POSE, SAFETY, STATE};
use forklift::forks;
use msgs::{DriveCmd, Frame, Header, MsgRef, Odometry, Pose2, Twist2};
use serde::Deserialize;

use crate::bus::{BusError, BusEvent, CanBus};
use crate::dbc::Database;
use crate::kinematics::{DiffDrive, TickOdometry, WheelRates};
use crate::protocol::{
    CounterGen, Counters, DriveCommand, DriveStatusFrame, ForkAction, ForkCommand, ForkStatus,
    ForkliftCan, FrameError, MessageKind, Payload, WheelFeedback,
};
use crate::supervisor::Supervisor;
pub use crate::supervisor::{StopReason, StopTicks};

/// Ports of the `can_bridge` operator.
pub const CAN_BRIDGE: OperatorSpec = OperatorSpec {
    name: "can_bridge",
    summary: "the forklift's drive over CAN (virtual bus rehearsal or SocketCAN): wheel setpoints out, odometry in; the clock",
    // The simulator bridge's ports, the forks' among them: a graph swaps one for the other.
    inputs: forklift::bridge::INPUTS,
    outputs: forklift::bridge::OUTPUTS,
};

/// The forks count as up (carrying) within this of [`forks::CARRY_HEIGHT_M`], m.
pub const FORK_HEIGHT_TOLERANCE_M: f64 = 0.005;

/// Registers `can_bridge` for a truck (SocketCAN only; `can_rehearsal::register` registers it with
/// the virtual bus rehearsal too).
pub fn register(r: &mut Registry) {
    r.register(CAN_BRIDGE, build);
}

/// Which transport the bridge uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BusKind {
    /// The in-process virtual bus with a simulated drive controller (rehearsal).
    #[default]
    Virtual,
    /// A Linux SocketCAN interface (the real truck; needs the `socketcan` feature).
    Socketcan,
}

/// Parameters of `can_bridge`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanBridgeParams {
    /// The DBC file, relative to the dataflow file. Default: the shipped `bridges/can/forklift.dbc`.
    #[serde(default)]
    pub dbc: Option<String>,
    /// `virtual` (default) or `socketcan`.
    #[serde(default)]
    pub bus: BusKind,
    /// The SocketCAN interface. Default `can0`.
    #[serde(default = "default_interface")]
    pub interface: String,
    /// Wheel radius, m. Default 0.10.
    #[serde(default = "default_wheel_radius")]
    pub wheel_radius_m: f64,
    /// Wheel track, m. Default 0.60.
    #[serde(default = "default_track")]
    pub track_m: f64,
    /// Encoder ticks per wheel revolution. Default 4096.
    #[serde(default = "default_ticks")]
    pub ticks_per_rev: u32,
    /// No fresh command within this long → zero command, ms. Default 200.
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: u64,
    /// Control period: one command frame per period, ms. Default 50 (20 Hz).
    #[serde(default = "default_period_ms")]
    pub period_ms: u64,
    /// For `bus: virtual`: the scenario whose world the simulated drive moves (and whose
    /// simulated lidar gives the scans), relative to the dataflow file (read by `can-rehearsal`).
    #[serde(default)]
    pub scenario: Option<String>,
}

fn default_interface() -> String {
    "can0".into()
}
fn default_wheel_radius() -> f64 {
    DiffDrive::default().wheel_radius_m
}
fn default_track() -> f64 {
    DiffDrive::default().track_m
}
fn default_ticks() -> u32 {
    DiffDrive::default().ticks_per_rev
}
fn default_watchdog_ms() -> u64 {
    200
}
fn default_period_ms() -> u64 {
    50
}

/// The bridge's own settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BridgeConfig {
    /// What the bridge takes the drive's geometry to be.
    pub kinematics: DiffDrive,
    /// Control period, ms.
    pub period_ms: u64,
    /// Watchdog and hold period, ms.
    pub watchdog_ms: u64,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            kinematics: DiffDrive::default(),
            period_ms: default_period_ms(),
            watchdog_ms: default_watchdog_ms(),
        }
    }
}

/// What the bridge saw and did.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct BridgeStats {
    /// Command frames sent.
    pub frames_sent: u64,
    /// Frames that could not be sent.
    pub send_failures: u64,
    /// Frames received and used.
    pub frames_used: u64,
    /// Frames dropped: checksum mismatch.
    pub dropped_checksum: u64,
    /// Frames dropped: length not the message's size.
    pub dropped_length: u64,
    /// Frames dropped: counter repeated, went back or jumped.
    pub dropped_counter: u64,
    /// Frames with an id the bridge does not listen to (or commands of another node).
    pub ignored: u64,
    /// Wheel count pairs refused: a change the wheels cannot make in the time since the last.
    pub implausible_ticks: u64,
    /// Drive commands from the graph refused: stamped in the future beyond the tolerance, or
    /// before the last one taken ([`forklift::bridge::CommandGate`]).
    pub refused_commands: u64,
    /// Error frames seen.
    pub error_frames: u64,
    /// Bus-off events.
    pub bus_off_events: u64,
    /// Receive calls the transport failed (each treated as an error frame).
    pub receive_errors: u64,
    /// Ticks stopped, by reason.
    pub stop_ticks: StopTicks,
    /// Why the bridge commands zero now, if it does.
    pub reason: Option<StopReason>,
    /// The last reason it commanded zero, and when (ns).
    pub last_reason: Option<(StopReason, u64)>,
    /// The drive's latest valid status.
    pub drive_status: Option<DriveStatusFrame>,
    /// The forks' latest valid status.
    pub fork_status: Option<ForkStatus>,
}

impl BridgeStats {
    /// Frames dropped for any reason.
    pub fn dropped(&self) -> u64 {
        self.dropped_checksum + self.dropped_length + self.dropped_counter
    }
}

/// Where the bridge copies its [`BridgeStats`] after every tick, for whoever runs it.
pub type StatsHandle = Arc<Mutex<BridgeStats>>;
/// What stands on the other side of the bus besides the drive.
///
/// On a truck nothing does ([`Truck`]): the bridge keeps the time, and its wheel odometry is the
/// pose. In a rehearsal a simulated world does: it keeps the time, localizes, scans, hears the
/// graph's state and path, and ends the run.
pub trait Plant: Send {
    /// The plant's clock, ns, if it keeps one (the bridge's own tick clock otherwise).
    fn time_ns(&self) -> Option<u64>;
    /// Advances the plant by one control period; the bridge's command for it is on the bus.
    fn step(&mut self, period_ns: u64);
    /// Sends the pose on the map, if the plant has one; `false`: the bridge sends its odometry.
    fn send_pose(&mut self, out: &mut Outputs) -> bool;
    /// Sends a scan, if one is due, and says its stamp (the stack's answer to it paces a
    /// rehearsal above real time: [`forklift::bridge::Pacer`]).
    fn send_scan(&mut self, out: &mut Outputs) -> Option<u64>;
    /// Hears what the graph sent the bridge's `state`, `path` and `safety` inputs.
    fn observe(&mut self, msg: MsgRef<'_>);
    /// Whether the run is over (its end then sent on `out`).
    fn finish(&mut self, out: &mut Outputs) -> Result<bool, OpError>;
    /// The run stops before the plant ended it.
    fn abandon(&mut self);
    /// The bridge's watchdog zeroed the drive this tick: the last command taken counted from
    /// `last_command_ns` (a simulated world keeps it for its report).
    fn watchdog_tripped(&mut self, _last_command_ns: u64) {}
    /// The bridge drives a fresh command this tick.
    fn command_fresh(&mut self) {}
}

/// A real truck: nothing but the drive on the bus.
#[derive(Debug, Clone, Copy, Default)]
pub struct Truck;

impl Plant for Truck {
    fn time_ns(&self) -> Option<u64> {
        None
    }
    fn step(&mut self, _period_ns: u64) {}
    fn send_pose(&mut self, _out: &mut Outputs) -> bool {
        false
    }
    fn send_scan(&mut self, _out: &mut Outputs) -> Option<u64> {
        None
    }
    fn observe(&mut self, _msg: MsgRef<'_>) {}
    fn finish(&mut self, _out: &mut Outputs) -> Result<bool, OpError> {
        Ok(false)
    }
    fn abandon(&mut self) {}
}

/// The CAN bridge as an operator.
pub struct CanBridge<P: Plant = Truck> {
    can: ForkliftCan,
    cfg: BridgeConfig,
    bus: Box<dyn CanBus>,
    plant: P,
    clock_ns: u64,
    started: bool,
    done: bool,
    cmd: Option<DriveCmd>,
    tx: CounterGen,
    counters: Counters,
    odom: TickOdometry,
    pending: [Option<(WheelFeedback, u8)>; 2],
    /// When the last pair of wheel counts was integrated, ns.
    last_pair_ns: Option<u64>,
    twist: Twist2,
    supervisor: Supervisor,
    /// Takes the drive commands; in a rehearsal above real time, says whether the plant's step
    /// waits for the answer to its scan (a truck sends no scan of its own, so it never waits).
    gate: forklift::bridge::CommandGate,
    stats: BridgeStats,
    stats_handle: Option<StatsHandle>,
    odom_seq: u64,
    pose_seq: u64,
    /// What the `forks` input asked: up (carrying) or down; `None` until asked.
    forks_target: Option<bool>,
    fork_tx: CounterGen,
    /// When the latest valid drive status came, by the bridge's clock.
    status_at_ns: Option<u64>,
}

impl CanBridge {
    /// A bridge on `bus` (a real one): it is the clock, one tick one period from 0; its odometry
    /// starts at `start`.
    pub fn new(can: ForkliftCan, bus: Box<dyn CanBus>, cfg: BridgeConfig, start: Pose2) -> Self {
        CanBridge::with_plant(can, bus, cfg, start, Truck)
    }
}

impl<P: Plant> CanBridge<P> {
    /// A bridge on `bus` with `plant` on its other side; the clock starts at the plant's time.
    pub fn with_plant(
        can: ForkliftCan,
        bus: Box<dyn CanBus>,
        cfg: BridgeConfig,
        start: Pose2,
        plant: P,
    ) -> Self {
        let clock_ns = plant.time_ns().unwrap_or(0);
        CanBridge {
            can,
            cfg,
            bus,
            plant,
            clock_ns,
            started: false,
            done: false,
            cmd: None,
            tx: CounterGen::default(),
            counters: Counters::default(),
            odom: TickOdometry::new(cfg.kinematics, start),
            pending: [None, None],
            last_pair_ns: None,
            twist: Twist2::default(),
            supervisor: Supervisor::new(cfg.watchdog_ms * 1_000_000, clock_ns),
            gate: forklift::bridge::CommandGate::new(cfg.watchdog_ms * 1_000_000),
            stats: BridgeStats::default(),
            stats_handle: None,
            odom_seq: 0,
            pose_seq: 0,
            forks_target: None,
            fork_tx: CounterGen::default(),
            status_at_ns: None,
        }
    }

    /// Copies the stats into `handle` after every tick.
    pub fn with_stats(mut self, handle: StatsHandle) -> Self {
        self.stats_handle = Some(handle);
        self
    }

    /// What the bridge saw and did.
    pub fn stats(&self) -> BridgeStats {
        self.stats
    }

    /// What is on the other side of the bus.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// What is on the other side of the bus, to act on it (a rehearsal's emergency stop).
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// The receiver's counter checks (the last counter accepted of each message).
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The wheel odometry's pose (odometry frame, heading unwrapped).
    pub fn odometry_pose(&self) -> Pose2 {
        self.odom.pose()
    }

    /// The bridge's time, ns: the plant's if it keeps one, else the bridge's own tick clock.
    pub fn time_ns(&self) -> u64 {
        self.plant.time_ns().unwrap_or(self.clock_ns)
    }

    fn period_ns(&self) -> u64 {
        self.cfg.period_ms * 1_000_000
    }

    /// Why the command must be zero at `now`, if it must.
    fn stop_reason(&mut self, now: u64) -> Option<StopReason> {
        let v = self.supervisor.verdict(now, self.gate.counts_from());
        if v.silent {
            // Whoever speaks next starts new counter sequences.
            for k in [
                MessageKind::WheelLeft,
                MessageKind::WheelRight,
                MessageKind::Status,
                MessageKind::ForkStatus,
            ] {
                self.counters.reset(k);
            }
        }
        v.stop
    }

    /// The command to send now: zero and disabled when a stop reason holds (counted and kept).
    fn command(&mut self, now: u64) -> DriveCommand {
        let reason = self.stop_reason(now);
        self.stats.reason = reason;
        if let Some(r) = reason {
            self.stats.stop_ticks.count(r);
            self.stats.last_reason = Some((r, now));
            if let (StopReason::Watchdog, Some(from)) = (r, self.gate.counts_from()) {
                self.plant.watchdog_tripped(from);
            }
            return DriveCommand::default();
        }
        if self.cmd.is_some() {
            self.plant.command_fresh();
        }
        match self.cmd {
            Some(c) if c.v_mps.is_finite() && c.omega_rps.is_finite() => {
                // Both wheels scaled together to the DBC's range: the curvature is kept (the
                // signals' own clamp, one by one, would straighten a turn).
                let w = self
                    .cfg
                    .kinematics
                    .wheel_rates(Twist2 {
                        v: c.v_mps,
                        omega: c.omega_rps,
                    })
                    .limited(self.can.max_wheel_command_radps());
                DriveCommand {
                    left_radps: w.left_radps,
                    right_radps: w.right_radps,
                    enable: true,
                }
            }
            // No command yet (or a malformed one): zero, disabled.
            _ => DriveCommand::default(),
        }
    }

    fn send_command(&mut self, cmd: DriveCommand) {
        let frame = self
            .can
            .encode(&Payload::DriveCommand(cmd), self.tx.next_value());
        self.send_frame(&frame);
    }

    /// Sends a frame, counting it (or the failure; bus off is remembered).
    fn send_frame(&mut self, frame: &crate::bus::CanFrame) {
        match self.bus.send(frame) {
            Ok(()) => self.stats.frames_sent += 1,
            Err(e) => {
                self.stats.send_failures += 1;
                if e == BusError::BusOff {
                    self.supervisor.bus_off_on_send();
                }
            }
        }
    }

    /// Drives the forks towards what was asked: up to the carrying height, or down to the
    /// bottom, then holds; nothing is sent until the forks are first asked for.
    fn send_forks(&mut self) {
        let Some(up) = self.forks_target else {
            return;
        };
        let st = self.stats.fork_status.unwrap_or_default();
        let action = if up && st.height_m < forks::CARRY_HEIGHT_M {
            ForkAction::Up
        } else if !up && !st.at_bottom {
            ForkAction::Down
        } else {
            ForkAction::Hold
        };
        let cmd = ForkCommand {
            action,
            speed_mps: forks::SPEED_MPS,
        };
        let frame = self
            .can
            .encode(&Payload::ForkCommand(cmd), self.fork_tx.next_value());
        self.send_frame(&frame);
    }

    /// Reads everything that arrived.
    fn poll(&mut self, now: u64) {
        loop {
            match self.bus.recv() {
                Ok(Some(BusEvent::Frame(f)))
                    if matches!(
                        self.can.kind_of(f.id()),
                        Some(MessageKind::DriveCommand | MessageKind::ForkCommand)
                    ) =>
                {
                    // Commands are the bridge's to send: another commander's are not obeyed.
                    self.stats.ignored += 1;
                }
                Ok(Some(BusEvent::Frame(f))) => match self.can.decode(&f) {
                    Ok((payload, ctr)) => match self.counters.accept(payload.kind(), ctr) {
                        Ok(()) => self.receive(payload, ctr, now),
                        Err(_) => self.stats.dropped_counter += 1,
                    },
                    Err(FrameError::UnknownId(_)) => self.stats.ignored += 1,
                    Err(FrameError::WrongLength { .. }) => self.stats.dropped_length += 1,
                    Err(FrameError::BadChecksum { .. }) => self.stats.dropped_checksum += 1,
                    Err(FrameError::StaleCounter { .. }) => self.stats.dropped_counter += 1,
                },
                Ok(Some(BusEvent::ErrorFrame)) => {
                    self.stats.error_frames += 1;
                    self.supervisor.raise(StopReason::ErrorFrames, now);
                }
                Ok(Some(BusEvent::BusOff)) => {
                    self.stats.bus_off_events += 1;
                    self.supervisor.bus_off(now);
                }
                // Held for a watchdog period after the recovery.
                Ok(Some(BusEvent::Restarted)) => self.supervisor.bus_restarted(now),
                Ok(None) => break,
                Err(_) => {
                    self.stats.receive_errors += 1;
                    self.supervisor.raise(StopReason::ErrorFrames, now);
                    break;
                }
            }
        }
    }

    /// Whether the counts' change since the last pair is one the wheels can make: at most twice
    /// the largest commandable wheel speed over the time since then (at least a period), plus
    /// two ticks.
    fn plausible(&self, left: u32, right: u32, now: u64) -> bool {
        let (Some((dl, dr)), Some(t0)) = (self.odom.steps(left, right), self.last_pair_ns) else {
            return true;
        };
        let dt_s = now.saturating_sub(t0).max(self.period_ns()) as f64 * 1e-9;
        let k = self.cfg.kinematics;
        let max_radps = self.can.max_wheel_command_radps().min(1e6);
        let bound = 2.0 * k.m_to_ticks(max_radps * k.wheel_radius_m * dt_s) + 2.0;
        (dl.abs() as f64) <= bound && (dr.abs() as f64) <= bound
    }

    fn receive(&mut self, payload: Payload, ctr: u8, now: u64) {
        match payload {
            Payload::Wheel(w, fb) => {
                self.stats.frames_used += 1;
                self.supervisor.feedback(w as usize, now);
                self.pending[w as usize] = Some((fb, ctr));
                // The two wheels of one sample carry the same counter: a pair is integrated only
                // when they match (a lost frame must not pair one wheel with the other's
                // previous sample).
                if let [Some((l, cl)), Some((r, cr))] = self.pending
                    && cl == cr
                {
                    self.pending = [None, None];
                    if !self.plausible(l.ticks, r.ticks, now) {
                        // An encoder glitch: refused, counted; the next pair sets the
                        // reference again (that step's motion is lost, not jumped over).
                        self.stats.implausible_ticks += 1;
                        self.odom.reset_reference();
                        self.last_pair_ns = None;
                        return;
                    }
                    self.last_pair_ns = Some(now);
                    self.odom.update(l.ticks, r.ticks);
                    self.twist = self.cfg.kinematics.twist(WheelRates {
                        left_radps: l.speed_radps,
                        right_radps: r.speed_radps,
                    });
                }
            }
            Payload::Status(s) => {
                self.stats.frames_used += 1;
                self.stats.drive_status = Some(s);
                self.supervisor.status(
                    now,
                    s.estop,
                    s.reset_request,
                    s.drive_fault.then_some(s.fault_code),
                );
                self.status_at_ns = Some(now);
            }
            Payload::ForkStatus(s) => {
                self.stats.frames_used += 1;
                self.stats.fork_status = Some(s);
            }
            // Filtered out before decoding (see `poll`).
            Payload::DriveCommand(_) | Payload::ForkCommand(_) => self.stats.ignored += 1,
        }
    }

    fn odometry_msg(&self, now: u64, seq: u64, frame: Frame) -> Odometry {
        let p = self.odom.pose();
        Odometry {
            header: Header::new(now, seq, frame),
            pose: Pose2::new(p.x, p.y, msgs::wrap_angle(p.yaw)),
            twist: self.twist,
        }
    }

    fn publish(&mut self, out: &mut Outputs) {
        let now = self.time_ns();
        if let Some(st) = self.stats.fork_status {
            out.send(
                FORKS,
                msgs::Forks {
                    header: Header::new(now, self.odom_seq, Frame::Base),
                    lifted: (st.height_m >= forks::CARRY_HEIGHT_M - FORK_HEIGHT_TOLERANCE_M).into(),
                    loaded: st.loaded.into(),
                },
            );
        }
        // The stop circuit as the drive last reported it, stamped when it did: a drive that falls
        // silent ages it, and the safety layer stops the truck.
        if let (Some(st), Some(at)) = (self.stats.drive_status, self.status_at_ns) {
            out.send(
                ESTOP,
                msgs::EmergencyStop {
                    header: Header::new(at, self.odom_seq, Frame::Base),
                    engaged: st.estop.into(),
                    reset: st.reset_request.into(),
                },
            );
        }
        let odom = self.odometry_msg(now, self.odom_seq, Frame::Odom);
        self.odom_seq += 1;
        if !self.plant.send_pose(out) {
            // No localization yet on the truck: the wheel odometry stands in for it.
            let pose = self.odometry_msg(now, self.pose_seq, Frame::Map);
            self.pose_seq += 1;
            out.send(POSE, pose);
        }
        out.send(ODOM, odom);
        if let Some(stamp) = self.plant.send_scan(out) {
            self.gate.pacer().asked(stamp);
        }
    }

    fn share_stats(&self) {
        if let Some(h) = &self.stats_handle
            && let Ok(mut s) = h.lock()
        {
            *s = self.stats();
        }
    }
}

impl<P: Plant> Operator for CanBridge<P> {
    /// Frames dropped (checksum, length, counter) and ticks it commanded zero, for any reason.
    fn counters(&self) -> flow::Counters {
        flow::Counters {
            rejected: self.stats.refused_commands,
            dropped: self.stats.dropped(),
            stops: self.stats.stop_ticks.total(),
            ..flow::Counters::default()
        }
    }

    /// In a rehearsal above real time, the step after a scan waits for the command that
    /// answers it ([`forklift::bridge::Pacer`]); on a truck, never.
    fn awaiting(&self) -> Option<std::time::Duration> {
        if self.done {
            return None;
        }
        self.gate.awaiting()
    }

    fn on_input(&mut self, input: In, msg: MsgRef<'_>, _out: &mut Outputs) -> Result<(), OpError> {
        match (input, msg) {
            (CMD, MsgRef::DriveCmd(c)) => {
                // Timed by the bridge's clock; a refused command is dropped and counted, the
                // last one taken ages on.
                match self.gate.offer(c.header.stamp_ns, self.time_ns()) {
                    Ok(()) => self.cmd = Some(*c),
                    Err(_) => self.stats.refused_commands += 1,
                }
            }
            (FORKS_CMD, MsgRef::Forks(f)) => self.forks_target = Some(f.lifted == 1),
            // On the truck there is no world to tell; in rehearsal the simulated one keeps them.
            (STATE, MsgRef::FsmState(_))
            | (PATH, MsgRef::Path(_))
            | (SAFETY, MsgRef::Safety(_))
            | (ESTIMATE, MsgRef::Odometry(_)) => self.plant.observe(msg),
            (_, m) => return Err(CAN_BRIDGE.unexpected(input, m)),
        }
        Ok(())
    }

    fn on_tick(&mut self, out: &mut Outputs) -> Result<(), OpError> {
        if self.done {
            return Ok(());
        }
        if self.started {
            self.gate.pacer().stepping();
            let now = self.time_ns();
            let cmd = self.command(now);
            self.send_command(cmd);
            self.send_forks();
            let period = self.period_ns();
            self.plant.step(period);
            self.clock_ns += period;
        }
        self.started = true;
        let now = self.time_ns();
        self.poll(now);
        self.publish(out);
        if self.plant.finish(out)? {
            self.done = true;
        }
        self.share_stats();
        Ok(())
    }

    fn on_stop(&mut self, _out: &mut Outputs) {
        // Safety's last word: whatever comes, the drive is told to stop and hold.
        self.cmd = None;
        self.send_command(DriveCommand::default());
        if !self.done {
            self.plant.abandon();
        }
        self.share_stats();
    }
}

/// A `can_bridge` node's parameters, read and checked, with its DBC loaded: what either bus
/// needs before its bridge is built.
pub struct Setup {
    /// The node's parameters.
    pub params: CanBridgeParams,
    /// The forklift's frames on the node's DBC.
    pub can: ForkliftCan,
    /// The bridge's settings.
    pub cfg: BridgeConfig,
}

/// Reads a `can_bridge` node's parameters and its DBC.
pub fn setup(ctx: &NodeContext<'_>) -> Result<Setup, flow::Diagnostic> {
    let p: CanBridgeParams = ctx.params()?;
    let id = ctx.id();
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !positive(p.wheel_radius_m) || !positive(p.track_m) {
        return Err(ctx.error(format!(
            "node `{id}`: wheel_radius_m and track_m must be positive"
        )));
    }
    if p.ticks_per_rev == 0 || p.watchdog_ms == 0 || p.period_ms == 0 {
        return Err(ctx.error(format!(
            "node `{id}`: ticks_per_rev, watchdog_ms and period_ms must be positive"
        )));
    }
    let db = match &p.dbc {
        Some(path) => Database::load(&ctx.resolve_path(path))?,
        None => Database::shipped()?,
    };
    let can = ForkliftCan::new(&db).map_err(|d| {
        let mut all = d.0.into_iter();
        let mut first = all.next().unwrap_or_else(|| db.source_error("invalid"));
        let rest: Vec<String> = all.map(|d| d.to_string()).collect();
        if !rest.is_empty() {
            first.message = format!(
                "{} ({} more: {})",
                first.message,
                rest.len(),
                rest.join("; ")
            );
        }
        first
    })?;
    let cfg = BridgeConfig {
        kinematics: DiffDrive {
            wheel_radius_m: p.wheel_radius_m,
            track_m: p.track_m,
            ticks_per_rev: p.ticks_per_rev,
        },
        period_ms: p.period_ms,
        watchdog_ms: p.watchdog_ms,
    };
    Ok(Setup {
        params: p,
        can,
        cfg,
    })
}

/// Builds the bridge of a truck (`bus: socketcan`) from its [`Setup`].
pub fn build_truck(ctx: &NodeContext<'_>, setup: Setup) -> Result<CanBridge, flow::Diagnostic> {
    let id = ctx.id();
    let Setup {
        params: p,
        can,
        cfg,
    } = setup;
    match p.bus {
        BusKind::Virtual => Err(ctx.error(format!(
            "node `{id}`: `bus: virtual` rehearses on a simulated truck, which this build of the bridge does not have (`can_rehearsal::register` adds it)"
        ))),
        BusKind::Socketcan => {
            if p.scenario.is_some() {
                return Err(ctx.error(format!(
                    "node `{id}`: `scenario` is for the virtual bus rehearsal; a SocketCAN truck drives in the real world"
                )));
            }
            let bus = crate::socketcan::open(&p.interface)
                .map_err(|e| ctx.error(format!("node `{id}`: {e}")))?;
            Ok(CanBridge::new(can, bus, cfg, Pose2::default()))
        }
    }
}

fn build(ctx: &NodeContext<'_>) -> Result<Box<dyn Operator>, flow::Diagnostic> {
    Ok(Box::new(build_truck(ctx, setup(ctx)?)?))
}
