//! The graph's clock at the moment a sensor's reading arrived (a scan decoded by the SICK driver,
//! one received from a ROS 2 driver).
//!
//! A scanner knows only its own time; the stack stamps everything on the drive's clock (the
//! bridge's odometry stamps: simulated time in a rehearsal, the CAN bridge's tick clock on a
//! truck). Fed the stamps of a message from the drive with the local instant each arrived,
//! [`ClockSync`] maps a local instant to that clock: the latest reference plus the time since
//! it, scaled by the rate the references advance at (1 on a truck; the `--speed` factor in a
//! paced rehearsal). The rate is the slope between the oldest and the newest reference of the
//! last [`WINDOW`], once they are at least [`MIN_SPAN`] apart (1 until then). Stamps it gives
//! never go back.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How far back references are kept for the rate.
pub const WINDOW: Duration = Duration::from_secs(2);
/// The shortest span of references the rate is measured over.
pub const MIN_SPAN: Duration = Duration::from_millis(500);

/// Local instants mapped onto the drive's clock.
#[derive(Debug, Clone, Default)]
pub struct ClockSync {
    refs: VecDeque<(Instant, u64)>,
    last: Option<u64>,
}

impl ClockSync {
    /// No reference yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A message from the drive stamped `stamp_ns` arrived at `at`. A stamp that goes back (a
    /// restarted drive) starts the references again.
    pub fn observe(&mut self, at: Instant, stamp_ns: u64) {
        if self.refs.back().is_some_and(|&(_, s)| stamp_ns < s) {
            self.refs.clear();
            self.last = None;
        }
        self.refs.push_back((at, stamp_ns));
        while let Some(&(t, _)) = self.refs.front() {
            if at.saturating_duration_since(t) > WINDOW && self.refs.len() > 2 {
                self.refs.pop_front();
            } else {
                break;
            }
        }
    }

    /// Whether a reference has been heard.
    pub fn synced(&self) -> bool {
        !self.refs.is_empty()
    }

    /// How fast the drive's clock runs against the local one.
    pub fn rate(&self) -> f64 {
        match (self.refs.front(), self.refs.back()) {
            (Some(&(t0, s0)), Some(&(t1, s1))) if t1.saturating_duration_since(t0) >= MIN_SPAN => {
                (s1 - s0) as f64 / t1.saturating_duration_since(t0).as_nanos() as f64
            }
            _ => 1.0,
        }
    }

    /// The drive's clock at `at`, ns; `None` before the first reference.
    pub fn stamp(&mut self, at: Instant) -> Option<u64> {
        let &(t, s) = self.refs.back()?;
        let since = match at.checked_duration_since(t) {
            Some(d) => d.as_nanos() as f64 * self.rate(),
            None => -(t.saturating_duration_since(at).as_nanos() as f64) * self.rate(),
        };
        let mapped = (s as f64 + since).max(0.0) as u64;
        let out = self.last.map_or(mapped, |l| mapped.max(l + 1));
        self.last = Some(out);
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn maps_onto_the_drive_clock_at_its_rate() {
        let t0 = Instant::now();
        let mut c = ClockSync::new();
        assert_eq!(c.stamp(t0), None);
        // A drive clock at 5 ms per local ms (a rehearsal at --speed 5), starting at 7 s.
        for k in 0..=20u64 {
            c.observe(
                t0 + Duration::from_millis(50 * k),
                7_000 * MS + 250 * MS * k,
            );
        }
        assert!((c.rate() - 5.0).abs() < 1e-9, "{}", c.rate());
        // 20 ms after the last reference (1 s local): 7 s + 5 s + 5 × 20 ms.
        let got = c.stamp(t0 + Duration::from_millis(1_020)).unwrap();
        assert_eq!(got, 12_100 * MS);
        // A scan decoded before the last reference maps before it, but never before a stamp
        // already given.
        let earlier = c.stamp(t0 + Duration::from_millis(990)).unwrap();
        assert_eq!(earlier, got + 1);
    }

    #[test]
    fn rate_one_until_the_span_is_long_enough_and_a_restart_resets() {
        let t0 = Instant::now();
        let mut c = ClockSync::new();
        c.observe(t0, 100 * MS);
        c.observe(t0 + Duration::from_millis(100), 400 * MS);
        assert_eq!(c.rate(), 1.0);
        assert_eq!(c.stamp(t0 + Duration::from_millis(110)).unwrap(), 410 * MS);
        // The drive restarted: its clock went back.
        c.observe(t0 + Duration::from_millis(200), 5 * MS);
        assert_eq!(c.stamp(t0 + Duration::from_millis(210)).unwrap(), 15 * MS);
    }

    #[test]
    fn old_references_leave_the_window() {
        let t0 = Instant::now();
        let mut c = ClockSync::new();
        // Rate 1 for 3 s, then rate 2: after the window has passed, the slope is the new one.
        for k in 0..=30u64 {
            c.observe(t0 + Duration::from_millis(100 * k), 100 * MS * k);
        }
        for k in 1..=30u64 {
            c.observe(
                t0 + Duration::from_millis(3_000 + 100 * k),
                3_000 * MS + 200 * MS * k,
            );
        }
        assert!((c.rate() - 2.0).abs() < 1e-9, "{}", c.rate());
    }
}
