//! The CAN bridge's safety supervisor: why the command must be zero now, from what the bus and
//! the drive said and when. It decides; the bridge ([`crate::operator`]) converts frames and
//! messages and obeys.
//!
//! The command is zero
//! - when no fresh command arrived within the watchdog period;
//! - while the drive reports an emergency stop, and after its release until the truck's reset
//!   button is pressed ([`forklift::estop`]: no restart on its own);
//! - while the drive reports a fault, and for a watchdog period after;
//! - while the bus is off, or after an error frame, for a watchdog period;
//! - when no valid wheel feedback arrived within the watchdog period (or no status within 2.5 ×
//!   that): the drive is silent;
//! - when one wheel's feedback has been missing for a watchdog period while the other's comes:
//!   the odometry needs both, so the pose would freeze while the truck moves.
//!
//! A command's freshness is timed by the bridge's clock ([`forklift::bridge::CommandGate`]):
//! the verdict is given the time the latest command counts from.

use forklift::estop::{EmergencyLatch, Latch};

/// Why the bridge commands zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// No fresh command within the watchdog period.
    Watchdog,
    /// The drive reports an emergency stop.
    EmergencyStop,
    /// The emergency stop was released and not yet reset.
    NotReset,
    /// The drive reports a fault.
    DriveFault {
        /// The drive's fault code.
        code: u8,
    },
    /// The CAN controller is (or was just) bus-off.
    BusOff,
    /// Error frames on the bus.
    ErrorFrames,
    /// No valid feedback or status from the drive in time.
    DriveSilent,
    /// One wheel's feedback is missing (the other's comes): no odometry.
    FeedbackLost {
        /// 0 left, 1 right.
        wheel: u8,
    },
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::Watchdog => write!(f, "no fresh command within the watchdog period"),
            StopReason::EmergencyStop => write!(f, "the drive reports an emergency stop"),
            StopReason::NotReset => write!(
                f,
                "the emergency stop was released but not reset (press the truck's reset button)"
            ),
            StopReason::DriveFault { code } => write!(f, "the drive reports fault {code}"),
            StopReason::BusOff => write!(f, "the CAN controller is bus-off"),
            StopReason::ErrorFrames => write!(f, "error frames on the CAN bus"),
            StopReason::DriveSilent => write!(f, "no valid feedback from the drive"),
            StopReason::FeedbackLost { wheel } => write!(
                f,
                "no feedback from the {} wheel",
                if *wheel == 0 { "left" } else { "right" }
            ),
        }
    }
}

/// Ticks the bridge commanded zero, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct StopTicks {
    /// [`StopReason::Watchdog`].
    pub watchdog: u64,
    /// [`StopReason::EmergencyStop`] and [`StopReason::NotReset`].
    pub emergency_stop: u64,
    /// [`StopReason::DriveFault`].
    pub drive_fault: u64,
    /// [`StopReason::BusOff`].
    pub bus_off: u64,
    /// [`StopReason::ErrorFrames`].
    pub error_frames: u64,
    /// [`StopReason::DriveSilent`].
    pub drive_silent: u64,
    /// [`StopReason::FeedbackLost`].
    pub feedback_lost: u64,
}

impl StopTicks {
    /// Counts one tick stopped for `r`.
    pub fn count(&mut self, r: StopReason) {
        match r {
            StopReason::Watchdog => self.watchdog += 1,
            StopReason::EmergencyStop | StopReason::NotReset => self.emergency_stop += 1,
            StopReason::DriveFault { .. } => self.drive_fault += 1,
            StopReason::BusOff => self.bus_off += 1,
            StopReason::ErrorFrames => self.error_frames += 1,
            StopReason::DriveSilent => self.drive_silent += 1,
            StopReason::FeedbackLost { .. } => self.feedback_lost += 1,
        }
    }

    /// All stopped ticks.
    pub fn total(&self) -> u64 {
        self.watchdog
            + self.emergency_stop
            + self.drive_fault
            + self.bus_off
            + self.error_frames
            + self.drive_silent
            + self.feedback_lost
    }
}

/// The supervisor's memory: the hazard in force, the bus state, when the drive last spoke.
#[derive(Debug, Clone, Copy)]
pub struct Supervisor {
    watchdog_ns: u64,
    /// The latest hazard and until when it holds, ns.
    hazard: Option<(StopReason, u64)>,
    /// The emergency stop's latch, from the drive's status.
    emergency: EmergencyLatch,
    bus_off: bool,
    /// When each wheel's feedback last came (left, right).
    last_feedback_ns: [u64; 2],
    last_status_ns: u64,
}

/// What the supervisor decided for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verdict {
    /// Why the command must be zero, if it must.
    pub stop: Option<StopReason>,
    /// The drive is silent: whoever speaks next starts new counter sequences.
    pub silent: bool,
}

impl Supervisor {
    /// A supervisor with a watchdog of `watchdog_ns`, the drive taken to have spoken at `now`.
    pub fn new(watchdog_ns: u64, now: u64) -> Self {
        Supervisor {
            watchdog_ns,
            hazard: None,
            emergency: EmergencyLatch::default(),
            bus_off: false,
            last_feedback_ns: [now, now],
            last_status_ns: now,
        }
    }

    /// A hazard seen at `now`: it holds for a watchdog period from then.
    pub fn raise(&mut self, reason: StopReason, now: u64) {
        self.hazard = Some((reason, now + self.watchdog_ns));
    }

    /// The bus went off (or could not send): held until it comes back.
    pub fn bus_off(&mut self, now: u64) {
        self.bus_off = true;
        self.raise(StopReason::BusOff, now);
    }

    /// A send failed with the bus off: held from the next verdict on.
    pub fn bus_off_on_send(&mut self) {
        self.bus_off = true;
    }

    /// The bus came back: still held for a watchdog period.
    pub fn bus_restarted(&mut self, now: u64) {
        self.bus_off = false;
        self.raise(StopReason::BusOff, now);
    }

    /// Valid feedback of `wheel` (0 left, 1 right) at `now`.
    pub fn feedback(&mut self, wheel: usize, now: u64) {
        if let Some(t) = self.last_feedback_ns.get_mut(wheel) {
            *t = now;
        }
    }

    /// A valid drive status at `now`: an emergency stop latches (until released and reset);
    /// a fault is a hazard.
    pub fn status(&mut self, now: u64, estop: bool, reset: bool, fault: Option<u8>) {
        self.last_status_ns = now;
        self.emergency.report(estop, reset);
        if let Some(code) = fault.filter(|_| !estop) {
            self.raise(StopReason::DriveFault { code }, now);
        }
    }

    /// Where the emergency stop stands.
    pub fn emergency(&self) -> Latch {
        self.emergency.latch()
    }

    /// Why the command must be zero at `now`, given when the latest command counts from (if
    /// one was taken; [`forklift::bridge::CommandGate::counts_from`]).
    pub fn verdict(&mut self, now: u64, command_from_ns: Option<u64>) -> Verdict {
        let wd = self.watchdog_ns;
        let quiet = self.last_feedback_ns.map(|t| now.saturating_sub(t) > wd);
        let silent = quiet == [true, true] || now.saturating_sub(self.last_status_ns) > wd * 5 / 2;
        if self.bus_off {
            self.raise(StopReason::BusOff, now);
        }
        match self.emergency.latch() {
            Latch::Clear => {}
            Latch::Engaged => {
                return Verdict {
                    stop: Some(StopReason::EmergencyStop),
                    silent,
                };
            }
            Latch::Released => {
                return Verdict {
                    stop: Some(StopReason::NotReset),
                    silent,
                };
            }
        }
        if let Some((r, until)) = self.hazard {
            if now < until {
                return Verdict {
                    stop: Some(r),
                    silent,
                };
            }
            self.hazard = None;
        }
        let stop = if silent {
            Some(StopReason::DriveSilent)
        } else if let Some(wheel) = quiet.iter().position(|&q| q) {
            Some(StopReason::FeedbackLost { wheel: wheel as u8 })
        } else {
            match command_from_ns {
                Some(t) if now.saturating_sub(t) > wd => Some(StopReason::Watchdog),
                _ => None,
            }
        };
        Verdict { stop, silent }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const WD: u64 = 200 * MS;

    /// The drive speaking every 10 ms up to `until`, the command fresh at each step.
    fn speaking(s: &mut Supervisor, from: u64, until: u64) {
        let mut t = from;
        while t <= until {
            s.feedback(0, t);
            s.feedback(1, t);
            s.status(t, false, false, None);
            t += 10 * MS;
        }
    }

    #[test]
    fn a_fresh_command_drives_and_a_stale_one_stops() {
        let mut s = Supervisor::new(WD, 0);
        speaking(&mut s, 0, 1000 * MS);
        let now = 1000 * MS;
        assert_eq!(s.verdict(now, Some(now - WD)).stop, None);
        assert_eq!(
            s.verdict(now, Some(now - WD - 1)).stop,
            Some(StopReason::Watchdog)
        );
        // No command yet is not a stop reason here: the bridge sends zero, disabled, anyway.
        assert_eq!(s.verdict(now, None).stop, None);
    }

    #[test]
    fn an_emergency_stop_holds_until_reset_and_a_fault_for_a_watchdog_period_after_it_clears() {
        let mut s = Supervisor::new(WD, 0);
        speaking(&mut s, 0, 100 * MS);
        s.status(100 * MS, true, false, None);
        assert_eq!(
            s.verdict(100 * MS, Some(100 * MS)).stop,
            Some(StopReason::EmergencyStop)
        );
        // Released: no time clears it (it used to drive again a watchdog period later).
        speaking(&mut s, 110 * MS, 500 * MS);
        assert_eq!(
            s.verdict(500 * MS, Some(500 * MS)).stop,
            Some(StopReason::NotReset)
        );
        // The reset button pressed: the truck may drive again.
        s.status(510 * MS, false, true, None);
        assert_eq!(s.verdict(510 * MS, Some(510 * MS)).stop, None);
        s.status(600 * MS, false, false, Some(7));
        assert_eq!(
            s.verdict(600 * MS, Some(600 * MS)).stop,
            Some(StopReason::DriveFault { code: 7 })
        );
    }

    #[test]
    fn bus_off_holds_until_the_bus_is_back_and_a_watchdog_period_after() {
        let mut s = Supervisor::new(WD, 0);
        speaking(&mut s, 0, 3000 * MS);
        s.bus_off_on_send();
        // Off for a second: the verdict at each tick renews the hold.
        for t in (1000..2000).step_by(50) {
            let now = t * MS;
            assert_eq!(s.verdict(now, Some(now)).stop, Some(StopReason::BusOff));
        }
        s.bus_restarted(2000 * MS);
        assert_eq!(
            s.verdict(2000 * MS + WD - 1, Some(2000 * MS + WD - 1)).stop,
            Some(StopReason::BusOff)
        );
        assert_eq!(s.verdict(2000 * MS + WD, Some(2000 * MS + WD)).stop, None);
    }

    #[test]
    fn a_silent_drive_stops_the_truck_and_restarts_the_counters() {
        let mut s = Supervisor::new(WD, 0);
        speaking(&mut s, 0, 100 * MS);
        let v = s.verdict(100 * MS + WD, Some(100 * MS + WD));
        assert_eq!(
            v,
            Verdict {
                stop: None,
                silent: false
            }
        );
        let v = s.verdict(100 * MS + WD + 1, Some(100 * MS + WD + 1));
        assert_eq!(
            v,
            Verdict {
                stop: Some(StopReason::DriveSilent),
                silent: true
            }
        );
        // Wheels speaking but no status for 2.5 watchdog periods: silent as well.
        let mut s = Supervisor::new(WD, 0);
        for t in (0..=600).step_by(10) {
            s.feedback(0, t * MS);
            s.feedback(1, t * MS);
        }
        assert!(!s.verdict(500 * MS, Some(500 * MS)).silent);
        assert_eq!(
            s.verdict(500 * MS + 1, Some(500 * MS + 1)).stop,
            Some(StopReason::DriveSilent)
        );
    }

    #[test]
    fn one_wheel_silent_for_a_watchdog_period_stops_the_truck_and_names_the_wheel() {
        let mut s = Supervisor::new(WD, 0);
        speaking(&mut s, 0, 100 * MS);
        // From 100 ms on only the left wheel (and the status) speak.
        let mut t = 110 * MS;
        while t <= 400 * MS {
            s.feedback(0, t);
            s.status(t, false, false, None);
            t += 10 * MS;
        }
        assert_eq!(s.verdict(100 * MS + WD, Some(100 * MS + WD)).stop, None);
        let v = s.verdict(100 * MS + WD + 1, Some(100 * MS + WD));
        assert_eq!(v.stop, Some(StopReason::FeedbackLost { wheel: 1 }));
        assert!(!v.silent, "the drive still speaks: its counters go on");
        assert_eq!(
            StopReason::FeedbackLost { wheel: 1 }.to_string(),
            "no feedback from the right wheel"
        );
    }
}
