//! A simulated drive controller on a CAN bus: it answers as the truck's traction and fork
//! controller does, and moves a [`sim::World`] (the same physics, lidar and ground truth as the
//! simulator bridge) by what it receives.
//!
//! Each [`SimDrive::step`] advances the world in substeps of its feedback period (10 ms). In each
//! substep it reads the bus — a `DriveCommand` is used only with the right length, a matching
//! checksum and a counter that advanced; anything else is dropped and counted — then applies the
//! wheel setpoints, clamped to the drive's wheel-speed limit, to the world, integrates its encoders
//! from the true wheel motion, and sends both wheels' feedback (100 Hz) and, when due, its status
//! and the forks' (10 Hz).
//!
//! It stops the wheels by itself when no valid `DriveCommand` arrived within its heartbeat timeout
//! (100 ms), when its emergency stop is pressed ([`EStopButton`]), on a fault
//! ([`SimDrive::set_fault`]) and when the command's enable bit is clear. After an emergency stop or
//! a fault it follows setpoints again only once it has received a command with the enable bit
//! clear (a deliberate re-enable), never straight away.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use forklift::forks;
use msgs::Twist2;
use sim::World;

use can_bridge::protocol::CounterGen;
use can_bridge::{
    BusEvent, CanBus, CanFrame, Counters, DiffDrive, DriveCommand, DriveStatusFrame, ForkAction,
    ForkCommand, ForkStatus, ForkliftCan, FrameError, MessageKind, Payload, Wheel, WheelFeedback,
    WheelRates,
};

/// The drive controller's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveConfig {
    /// The truck's true wheel geometry and encoders (the bridge has its own idea of them).
    pub kinematics: DiffDrive,
    /// Largest wheel speed the drive follows, rad/s; larger setpoints are scaled down together.
    /// Default 15 (1.5 m/s at the rim of a 0.10 m wheel).
    pub max_wheel_radps: f64,
    /// No valid command for longer than this → the wheels are stopped, ms. Default 100.
    pub heartbeat_timeout_ms: u64,
    /// Period of the wheel feedback frames and of the control substeps, ms. Default 10 (100 Hz).
    pub feedback_period_ms: u64,
    /// Period of the status frames, ms. Default 100 (10 Hz).
    pub status_period_ms: u64,
    /// The encoders' count at the start (near the wrap by default, so that every run crosses it).
    pub encoder_start_ticks: u32,
    /// Battery voltage at rest, V. Default 48.
    pub battery_v: f64,
    /// State of charge at the start, %. Default 80.
    pub soc_pct: f64,
    /// Battery capacity, J (for the state of charge). Default 48 V × 100 Ah.
    pub battery_capacity_j: f64,
    /// Highest fork position, m. Default 1.5.
    pub fork_max_height_m: f64,
    /// Fastest fork speed, m/s. Default 0.25.
    pub fork_max_speed_mps: f64,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            kinematics: DiffDrive::default(),
            max_wheel_radps: 15.0,
            heartbeat_timeout_ms: 100,
            feedback_period_ms: 10,
            status_period_ms: 100,
            encoder_start_ticks: u32::MAX - 8191,
            battery_v: 48.0,
            soc_pct: 80.0,
            battery_capacity_j: 48.0 * 100.0 * 3600.0,
            fork_max_height_m: 1.5,
            fork_max_speed_mps: 0.25,
        }
    }
}

impl DriveConfig {
    /// The default drive on the truck of `world` (its wheel track).
    pub fn for_world(world: &World) -> Self {
        let mut c = DriveConfig::default();
        c.kinematics.track_m = world.scenario().robot.track_m;
        c
    }
}

/// The emergency-stop input and the truck's reset button: shared buttons a test (or a
/// supervisor) presses.
#[derive(Debug, Clone, Default)]
pub struct EStopButton(Arc<[AtomicBool; 2]>);

impl EStopButton {
    /// Opens the emergency-stop circuit.
    pub fn press(&self) {
        self.0[0].store(true, Ordering::SeqCst);
    }
    /// Closes it again.
    pub fn release(&self) {
        self.0[0].store(false, Ordering::SeqCst);
    }
    /// Whether it is pressed.
    pub fn is_pressed(&self) -> bool {
        self.0[0].load(Ordering::SeqCst)
    }
    /// Presses (`true`) or lets go of (`false`) the reset button.
    pub fn hold_reset(&self, pressed: bool) {
        self.0[1].store(pressed, Ordering::SeqCst);
    }
    /// Whether the reset button is pressed.
    pub fn reset_pressed(&self) -> bool {
        self.0[1].load(Ordering::SeqCst)
    }
}

/// What the drive saw and did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct DriveStats {
    /// Valid `DriveCommand` frames used.
    pub commands_accepted: u64,
    /// Frames dropped: checksum mismatch.
    pub dropped_checksum: u64,
    /// Frames dropped: length not the message's size.
    pub dropped_length: u64,
    /// Frames dropped: counter repeated, went back or jumped.
    pub dropped_counter: u64,
    /// Frames with an id the drive does not listen to.
    pub ignored: u64,
    /// Times the heartbeat timeout stopped the wheels (each loss counted once).
    pub heartbeat_trips: u64,
    /// Error frames seen.
    pub error_frames: u64,
    /// Bus-off events.
    pub bus_off_events: u64,
    /// Frames that could not be sent.
    pub send_failures: u64,
    /// Wheel feedback frames sent.
    pub feedback_sent: u64,
    /// Status frames sent.
    pub status_sent: u64,
}

/// The simulated drive controller. It owns the world.
pub struct SimDrive {
    world: World,
    bus: Box<dyn CanBus>,
    can: ForkliftCan,
    cfg: DriveConfig,
    setpoint: WheelRates,
    enable: bool,
    armed: bool,
    last_cmd_ns: Option<u64>,
    counters: Counters,
    heartbeat_lost: bool,
    estop: EStopButton,
    fault: Option<u8>,
    /// A wheel whose feedback frames are not sent (a rehearsed fault).
    silent_wheel: Option<usize>,
    encoder_ticks: [f64; 2],
    tx: [CounterGen; 6],
    next_feedback_ns: u64,
    next_status_ns: u64,
    fork_cmd: ForkCommand,
    fork_height_m: f64,
    fork_moving: bool,
    stats: DriveStats,
}

impl SimDrive {
    /// A drive on `bus`, speaking the protocol `can`, moving `world`.
    pub fn new(world: World, bus: Box<dyn CanBus>, can: ForkliftCan, cfg: DriveConfig) -> Self {
        let t0 = world.time_ns();
        let start = f64::from(cfg.encoder_start_ticks);
        Self {
            world,
            bus,
            can,
            cfg,
            setpoint: WheelRates::default(),
            enable: false,
            armed: true,
            last_cmd_ns: None,
            counters: Counters::default(),
            heartbeat_lost: true,
            estop: EStopButton::default(),
            fault: None,
            silent_wheel: None,
            encoder_ticks: [start, start],
            tx: [CounterGen::default(); 6],
            next_feedback_ns: t0,
            next_status_ns: t0,
            fork_cmd: ForkCommand::default(),
            fork_height_m: 0.0,
            fork_moving: false,
            stats: DriveStats::default(),
        }
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, to read its sensors (lidar, localization) or tell it the FSM's state.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// Gives the world back.
    pub fn into_world(self) -> World {
        self.world
    }

    /// The emergency-stop input.
    pub fn estop_button(&self) -> EStopButton {
        self.estop.clone()
    }

    /// Raises (`Some(code)`) or clears (`None`) a drive fault.
    pub fn set_fault(&mut self, code: Option<u8>) {
        self.fault = code;
    }

    /// Stops (`Some(0)` left, `Some(1)` right) or resumes (`None`) sending one wheel's feedback
    /// frames: a rehearsed cable or encoder fault.
    pub fn silence_wheel(&mut self, wheel: Option<usize>) {
        self.silent_wheel = wheel;
    }

    /// Adds `ticks` to one wheel's encoder count at once (0 left, 1 right): a rehearsed encoder
    /// glitch.
    pub fn jump_encoder(&mut self, wheel: usize, ticks: f64) {
        if let Some(t) = self.encoder_ticks.get_mut(wheel) {
            *t += ticks;
        }
    }

    /// What the drive saw and did.
    pub fn stats(&self) -> DriveStats {
        self.stats
    }

    /// The settings.
    pub fn config(&self) -> &DriveConfig {
        &self.cfg
    }

    /// Whether the heartbeat timeout has the wheels stopped.
    pub fn heartbeat_lost(&self) -> bool {
        self.heartbeat_lost
    }

    /// The encoders' current counts (left, right).
    pub fn encoder_ticks(&self) -> (u32, u32) {
        (
            wrap_ticks(self.encoder_ticks[0]),
            wrap_ticks(self.encoder_ticks[1]),
        )
    }

    /// The wheel setpoints the drive follows now (zero when it holds the wheels).
    pub fn applied(&self) -> WheelRates {
        if self.holding() {
            WheelRates::default()
        } else {
            self.setpoint.limited(self.cfg.max_wheel_radps)
        }
    }

    fn holding(&self) -> bool {
        self.heartbeat_lost
            || !self.enable
            || !self.armed
            || self.estop.is_pressed()
            || self.fault.is_some()
    }

    /// Advances `dt_ns` of sim time in substeps of the feedback period.
    pub fn step(&mut self, dt_ns: u64) {
        let end = self.world.time_ns() + dt_ns;
        let period = self.cfg.feedback_period_ms.max(1) * 1_000_000;
        while self.world.time_ns() < end {
            let h_ns = period.min(end - self.world.time_ns());
            self.substep(h_ns);
        }
    }

    fn substep(&mut self, h_ns: u64) {
        self.poll();
        self.supervise();
        let cmd = self.cfg.kinematics.twist(self.applied());
        let before = self.world.truth_twist();
        self.world.step(h_ns as f64 * 1e-9, cmd);
        let after = self.world.truth_twist();
        self.integrate_encoders(before, after, h_ns as f64 * 1e-9);
        self.move_forks(h_ns as f64 * 1e-9);
        let now = self.world.time_ns();
        if now >= self.next_feedback_ns {
            self.send_feedback(after);
            let p = self.cfg.feedback_period_ms.max(1) * 1_000_000;
            while self.next_feedback_ns <= now {
                self.next_feedback_ns += p;
            }
        }
        if now >= self.next_status_ns {
            self.send_status(after);
            let p = self.cfg.status_period_ms.max(1) * 1_000_000;
            while self.next_status_ns <= now {
                self.next_status_ns += p;
            }
        }
    }

    /// Reads everything pending on the bus.
    fn poll(&mut self) {
        loop {
            match self.bus.recv() {
                Ok(Some(BusEvent::Frame(f))) => self.receive(&f),
                Ok(Some(BusEvent::ErrorFrame)) => self.stats.error_frames += 1,
                Ok(Some(BusEvent::BusOff)) => self.stats.bus_off_events += 1,
                Ok(Some(BusEvent::Restarted)) => {}
                Ok(None) | Err(_) => break,
            }
        }
    }

    fn receive(&mut self, f: &CanFrame) {
        let now = self.world.time_ns();
        // Only the commands are for the drive: anything else is not even checked.
        if !matches!(
            self.can.kind_of(f.id()),
            Some(MessageKind::DriveCommand | MessageKind::ForkCommand)
        ) {
            self.stats.ignored += 1;
            return;
        }
        match self.can.decode(f) {
            Ok((Payload::DriveCommand(c), ctr)) => {
                match self.counters.accept(MessageKind::DriveCommand, ctr) {
                    Ok(()) => self.accept_command(c, now),
                    Err(_) => self.stats.dropped_counter += 1,
                }
            }
            Ok((Payload::ForkCommand(c), ctr)) => {
                match self.counters.accept(MessageKind::ForkCommand, ctr) {
                    Ok(()) => self.fork_cmd = c,
                    Err(_) => self.stats.dropped_counter += 1,
                }
            }
            // What the drive itself sends is not for it.
            Ok(_) | Err(FrameError::UnknownId(_)) => self.stats.ignored += 1,
            Err(FrameError::WrongLength { .. }) => self.stats.dropped_length += 1,
            Err(FrameError::BadChecksum { .. }) => self.stats.dropped_checksum += 1,
            Err(FrameError::StaleCounter { .. }) => self.stats.dropped_counter += 1,
        }
    }

    fn accept_command(&mut self, c: DriveCommand, now: u64) {
        self.stats.commands_accepted += 1;
        self.last_cmd_ns = Some(now);
        self.setpoint = WheelRates {
            left_radps: c.left_radps,
            right_radps: c.right_radps,
        };
        self.enable = c.enable;
        // Re-armed by a deliberate disable once the stop condition is gone.
        if !c.enable && !self.estop.is_pressed() && self.fault.is_none() {
            self.armed = true;
        }
    }

    fn supervise(&mut self) {
        let now = self.world.time_ns();
        let timeout = self.cfg.heartbeat_timeout_ms * 1_000_000;
        let lost = match self.last_cmd_ns {
            Some(t) => now.saturating_sub(t) > timeout,
            None => true,
        };
        if lost {
            if !self.heartbeat_lost {
                self.stats.heartbeat_trips += 1;
            }
            self.setpoint = WheelRates::default();
            // Whoever speaks next starts a new counter sequence.
            self.counters.reset(MessageKind::DriveCommand);
        }
        self.heartbeat_lost = lost;
        if self.estop.is_pressed() || self.fault.is_some() {
            self.armed = false;
        }
    }

    /// The encoders count the wheels' true rotation (the mean of the speeds at both ends of the
    /// substep: exact for the drive's linear ramps).
    fn integrate_encoders(&mut self, before: Twist2, after: Twist2, h_s: f64) {
        let k = &self.cfg.kinematics;
        let mean = Twist2 {
            v: (before.v + after.v) / 2.0,
            omega: (before.omega + after.omega) / 2.0,
        };
        let w = k.wheel_rates(mean);
        let per_rad = k.ticks_per_rev as f64 / std::f64::consts::TAU;
        self.encoder_ticks[0] += w.left_radps * h_s * per_rad;
        self.encoder_ticks[1] += w.right_radps * h_s * per_rad;
    }

    fn move_forks(&mut self, h_s: f64) {
        let speed = self
            .fork_cmd
            .speed_mps
            .clamp(0.0, self.cfg.fork_max_speed_mps);
        let stopped = self.estop.is_pressed() || self.fault.is_some();
        let dir = match self.fork_cmd.action {
            _ if stopped => 0.0,
            ForkAction::Hold => 0.0,
            ForkAction::Up => 1.0,
            ForkAction::Down => -1.0,
        };
        let h0 = self.fork_height_m;
        self.fork_height_m =
            (h0 + dir * speed * h_s).clamp(0.0, self.cfg.fork_max_height_m.max(0.0));
        self.fork_moving = self.fork_height_m != h0;
        // The world's forks (and its bin): up once at the carrying height, down at the bottom.
        let (up, _) = self.world.forks();
        if !up && self.fork_height_m >= forks::CARRY_HEIGHT_M {
            self.world.set_forks(true);
        } else if up && self.fork_height_m <= 0.0 {
            self.world.set_forks(false);
        }
    }

    fn send(&mut self, payload: Payload) {
        let ctr = self.tx[payload.kind() as usize].next_value();
        let frame = self.can.encode(&payload, ctr);
        if self.bus.send(&frame).is_err() {
            self.stats.send_failures += 1;
        }
    }

    /// Both wheels of one sample, with the same counter value (the bridge pairs them by it).
    fn send_feedback(&mut self, twist: Twist2) {
        let w = self.cfg.kinematics.wheel_rates(twist);
        let (l, r) = self.encoder_ticks();
        for (k, wheel, speed_radps, ticks) in [
            (0, Wheel::Left, w.left_radps, l),
            (1, Wheel::Right, w.right_radps, r),
        ] {
            if self.silent_wheel == Some(k) {
                continue;
            }
            self.send(Payload::Wheel(wheel, WheelFeedback { speed_radps, ticks }));
            self.stats.feedback_sent += 1;
        }
    }

    fn send_status(&mut self, twist: Twist2) {
        let used = self.world.metrics().energy_j;
        let status = DriveStatusFrame {
            drive_fault: self.fault.is_some(),
            estop: self.estop.is_pressed() || self.world.emergency_stop().0,
            reset_request: self.estop.reset_pressed() || self.world.emergency_stop().1,
            heartbeat_lost: self.heartbeat_lost,
            drive_enabled: !self.holding(),
            fault_code: self.fault.unwrap_or(0),
            // A little sag under load.
            battery_v: self.cfg.battery_v - 0.8 * twist.v.abs(),
            soc_pct: (self.cfg.soc_pct - 100.0 * used / self.cfg.battery_capacity_j).max(0.0),
            motor_temp_c: 30.0 + 5.0 * twist.v.abs(),
        };
        self.send(Payload::Status(status));
        let fork = ForkStatus {
            height_m: self.fork_height_m,
            at_bottom: self.fork_height_m <= 0.0,
            at_top: self.fork_height_m >= self.cfg.fork_max_height_m,
            moving: self.fork_moving,
            loaded: self.world.forks().1,
        };
        self.send(Payload::ForkStatus(fork));
        self.stats.status_sent += 1;
    }
}

fn wrap_ticks(t: f64) -> u32 {
    // The counter wraps at 2³²: the floor of the count, modulo 2³².
    (t.floor() as i64).rem_euclid(1 << 32) as u32
}
