//! The decision: what the safety layer makes of one command, and the stop it holds.

use forklift::estop::{EmergencyLatch, Latch};
use msgs::{Point2, SafetyAction, SafetyReason, Twist2};

use crate::{Field, SafetyParams};

/// What the guard is told with a command.
#[derive(Clone, Copy)]
pub struct Situation<'a> {
    /// The command's stamp (the time it decides for), ns.
    pub now_ns: u64,
    /// The command asked for.
    pub cmd: Twist2,
    /// The truck's measured body velocity (the bridge's odometry), if any yet.
    pub measured: Option<Twist2>,
    /// The latest scan's returns in the body frame, the truck's own removed, and the scan's
    /// stamp; `None` before the first scan.
    pub scan: Option<(&'a [Point2], u64)>,
    /// The odometry's stamp, ns.
    pub odom_ns: Option<u64>,
    /// Whether the forks carry a load.
    pub loaded: bool,
    /// Whether the scanner sees `p` (body frame); `None`: it sees everything around.
    pub sees: Option<&'a dyn Fn(Point2) -> bool>,
}

/// What the guard decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The command to pass on.
    pub out: Twist2,
    /// What was done.
    pub action: SafetyAction,
    /// Why.
    pub reason: SafetyReason,
    /// How far the protective field reached beyond the footprint, m.
    pub field_m: f64,
}

impl Decision {
    /// A zero command, for `reason`, with the protective field's reach `field_m`.
    fn zero(reason: SafetyReason, field_m: f64) -> Self {
        Decision {
            out: Twist2::default(),
            action: SafetyAction::Stopped,
            reason,
            field_m,
        }
    }
}

/// The safety layer's memory: the stop it holds, the last command it passed on, its counts.
#[derive(Debug, Clone)]
pub struct Guard {
    p: SafetyParams,
    /// A protective stop in force, and since when the field has been clear.
    latched: Option<Option<u64>>,
    /// The emergency stop's latch ([`forklift::estop`]).
    emergency: EmergencyLatch,
    /// The latest emergency-stop report's stamp.
    emergency_seen: Option<u64>,
    /// (stamp, command) last passed on.
    last: Option<(u64, Twist2)>,
    stops: u64,
    caps: u64,
}

impl Guard {
    /// A guard with checked parameters ([`SafetyParams::validate`]).
    pub fn new(p: SafetyParams) -> Result<Self, crate::ParamsError> {
        p.validate()?;
        Ok(Self {
            p,
            latched: None,
            emergency: EmergencyLatch::default(),
            emergency_seen: None,
            last: None,
            stops: 0,
            caps: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SafetyParams {
        &self.p
    }

    /// Decisions that stopped the truck so far.
    pub fn stops(&self) -> u64 {
        self.stops
    }

    /// Decisions that capped a command so far.
    pub fn caps(&self) -> u64 {
        self.caps
    }

    /// Whether an object lies in the protective field of the truck's motion — as the command asks
    /// it (it may speed up to it within the reaction time) and at the measured speed along the
    /// command's arc (it may be faster than asked). The measured yaw rate is used only for a turn
    /// in place: odometry's yaw rate is noisy, and an arc bent by its noise toward a box the
    /// truck passes closely is not where the truck goes.
    pub fn intrudes(&self, s: &Situation<'_>, cmd: Twist2) -> (bool, f64) {
        let fp = self.p.footprint(s.loaded);
        let measured = s.measured.map(|m| {
            if cmd.v.abs() > 0.05 {
                Twist2 {
                    v: m.v,
                    omega: m.v * cmd.omega / cmd.v,
                }
            } else {
                m
            }
        });
        let mut reach: f64 = 0.0;
        let mut hit = false;
        // The measured motion's field only where it differs from the command's.
        let measured = measured.filter(|m| *m != cmd);
        for m in [Some(cmd), measured].into_iter().flatten() {
            let f = Field::protective(fp, m.v, m.omega, &self.p);
            reach = reach.max(f.reach_m());
            if let Some((pts, _)) = s.scan {
                hit |= holds_object(&f, pts, self.p.min_returns);
            }
        }
        (hit, reach)
    }

    /// A protective stop at `now_ns` between commands (a scan showed a return in the field of
    /// the motion last passed on): counted, latched, zero.
    pub fn stop_now(&mut self, now_ns: u64, field_m: f64) -> Decision {
        self.latched = Some(None);
        self.stops += 1;
        self.last = Some((now_ns, Twist2::default()));
        Decision::zero(SafetyReason::ProtectiveField, field_m)
    }

    /// The drive's emergency-stop circuit as reported at `now_ns` ([`EmergencyLatch::report`]):
    /// engaged, the truck stops; released, it stays stopped until the reset button is pressed.
    pub fn emergency(&mut self, now_ns: u64, engaged: bool, reset: bool) -> Latch {
        self.emergency_seen = Some(now_ns);
        self.emergency.report(engaged, reset)
    }

    /// Where the emergency stop stands.
    pub fn emergency_latch(&self) -> Latch {
        self.emergency.latch()
    }

    /// A zero at `now_ns` between commands, for the emergency stop just engaged: counted.
    pub fn emergency_now(&mut self, now_ns: u64) -> Decision {
        self.stops += 1;
        self.last = Some((now_ns, Twist2::default()));
        Decision::zero(SafetyReason::EmergencyStop, 0.0)
    }

    /// The decision at `now_ns` when the tracker has fallen silent: its last command passed on is
    /// older than `stale_s` — zero, `stale`, counted; `None` while it speaks, or before it first
    /// did. The bridge's watchdog zeroes the drive; the layer says why.
    pub fn silent_now(&mut self, now_ns: u64) -> Option<Decision> {
        let (t, _) = self.last?;
        if now_ns.saturating_sub(t) <= (self.p.stale_s * 1e9) as u64 {
            return None;
        }
        self.stops += 1;
        self.last = Some((t, Twist2::default()));
        Some(Decision::zero(SafetyReason::Stale, 0.0))
    }

    /// The command last passed on, if any.
    pub fn last_out(&self) -> Option<Twist2> {
        self.last.map(|(_, c)| c)
    }

    /// Decides on the command of `s`: zero when stale or a return is in the protective field
    /// (and while the stop holds), slower in the warning field, where the scanner is blind, or
    /// beyond a limit; else unchanged.
    pub fn decide(&mut self, s: &Situation<'_>) -> Decision {
        let d = self.decide_inner(s);
        match d.action {
            SafetyAction::Stopped => self.stops += 1,
            SafetyAction::Capped => self.caps += 1,
            SafetyAction::Pass => {}
        }
        self.last = Some((s.now_ns, d.out));
        d
    }

    fn decide_inner(&mut self, s: &Situation<'_>) -> Decision {
        let p = self.p;
        let zero = Decision::zero;
        if self.emergency.holds() {
            return zero(SafetyReason::EmergencyStop, 0.0);
        }
        let stale_ns = (p.stale_s * 1e9) as u64;
        let old = |t: Option<u64>| t.is_none_or(|t| s.now_ns.saturating_sub(t) > stale_ns);
        // The emergency-stop report, once heard, must stay fresh: a silent one could hide a stop.
        if !(s.cmd.v.is_finite() && s.cmd.omega.is_finite())
            || old(s.scan.map(|(_, t)| t))
            || old(s.odom_ns)
            || self.emergency_seen.is_some_and(|t| old(Some(t)))
        {
            return zero(SafetyReason::Stale, 0.0);
        }
        // Limits, then how fast the command may grow from the last one passed on.
        let lim = p.limits(s.loaded);
        let asked = Twist2 {
            v: s.cmd.v.clamp(-lim.max_reverse_mps, lim.max_mps),
            omega: s
                .cmd
                .omega
                .clamp(-lim.max_yaw_rate_rps, lim.max_yaw_rate_rps),
        };
        let mut out = asked;
        if let Some((t, last)) = self.last {
            // Growth counts from the faster of the last command passed on and the truck's own
            // motion: after a cap, the command may come back to what the truck still does.
            let dt = s.now_ns.saturating_sub(t) as f64 * 1e-9;
            let m = s.measured.unwrap_or_default();
            let base = |a: f64, b: f64| {
                if a * b > 0.0 && b.abs() > a.abs() {
                    b
                } else {
                    a
                }
            };
            out.v = grow_at_most(base(last.v, m.v), out.v, lim.max_accel_mps2 * dt);
            out.omega = grow_at_most(
                base(last.omega, m.omega),
                out.omega,
                lim.max_yaw_accel_rps2 * dt,
            );
        }
        let changed = |a: f64, b: f64| (a - b).abs() > 1e-9;
        let mut reason = if changed(out.v, s.cmd.v) || changed(out.omega, s.cmd.omega) {
            SafetyReason::Limit
        } else {
            SafetyReason::None
        };
        let fp = p.footprint(s.loaded);
        // Where the scanner cannot watch the field's leading edge: slow.
        if let Some(sees) = s.sees
            && out.v.abs() > p.blind_mps
            && !Field::protective(fp, out.v, out.omega, &p)
                .leading_corners()
                .iter()
                .all(|&c| sees(c))
        {
            out = scaled(out, p.blind_mps);
            reason = SafetyReason::Blind;
        }
        // The warning field of the command: slow.
        if out.v.abs() > p.warning_mps
            && let Some((pts, _)) = s.scan
        {
            let w = Field::warning(fp, out.v, out.omega, &p);
            if holds_object(&w, pts, p.min_returns) {
                out = scaled(out, p.warning_mps);
                reason = SafetyReason::WarningField;
            }
        }
        let (hit, reach) = self.intrudes(s, out);
        if hit {
            self.latched = Some(None);
            return zero(SafetyReason::ProtectiveField, reach);
        }
        if let Some(clear_since) = self.latched {
            // Released only for a motion that is clear as asked, not merely as the growth limit
            // lets it start: a command that would drive into the object again (a rogue tracker
            // asking full speed) keeps the stop, instead of creeping on in short steps.
            if asked != out && self.intrudes(s, asked).0 {
                self.latched = Some(None);
                return zero(SafetyReason::Latched, reach);
            }
            let since = clear_since.unwrap_or(s.now_ns);
            if s.now_ns.saturating_sub(since) < (p.hold_s * 1e9) as u64 {
                self.latched = Some(Some(since));
                return zero(SafetyReason::Latched, reach);
            }
            self.latched = None;
        }
        Decision {
            out,
            action: if reason == SafetyReason::None {
                SafetyAction::Pass
            } else {
                SafetyAction::Capped
            },
            reason,
            field_m: reach,
        }
    }
}

/// Whether at least `min` of `pts` lie in `f`.
fn holds_object(f: &Field, pts: &[Point2], min: u32) -> bool {
    pts.iter()
        .filter(|&&q| f.contains(q))
        .take(min as usize)
        .count()
        >= min as usize
}

/// `next`, its magnitude grown from `last`'s by at most `step`; shrinking toward zero is never
/// held back, and past zero (a change of direction) the growth counts from zero.
fn grow_at_most(last: f64, next: f64, step: f64) -> f64 {
    // Through zero the growth starts from zero: braking is free, the other way is not.
    let base = if next * last < 0.0 { 0.0 } else { last.abs() };
    if next.abs() <= base {
        return next;
    }
    next.signum() * next.abs().min(base + step)
}

/// The command slowed to speed `v_max` along the same arc (the yaw rate scaled with it).
fn scaled(c: Twist2, v_max: f64) -> Twist2 {
    if c.v.abs() <= v_max {
        return c;
    }
    let k = v_max / c.v.abs();
    Twist2 {
        v: c.v * k,
        omega: c.omega * k,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn situation<'a>(now_ms: u64, v: f64, pts: &'a [Point2]) -> Situation<'a> {
        Situation {
            now_ns: now_ms * MS,
            cmd: Twist2 { v, omega: 0.0 },
            measured: Some(Twist2 { v, omega: 0.0 }),
            scan: Some((pts, now_ms * MS)),
            odom_ns: Some(now_ms * MS),
            loaded: false,
            sees: None,
        }
    }

    #[test]
    fn a_return_in_the_field_stops_at_once_and_the_stop_holds_until_clear_for_the_hold_time() {
        let mut g = Guard::new(SafetyParams::default()).unwrap();
        let clear = [Point2::new(5.0, 0.0)];
        let d = g.decide(&situation(0, 0.6, &clear));
        assert_eq!(d.action, SafetyAction::Pass);
        assert_eq!(d.out.v, 0.6);
        // 0.6 m/s: 0.12 + 0.36 + 0.10 = 0.58 m ahead of the 0.45 m front.
        let inside = [Point2::new(0.45 + 0.55, 0.1); 3];
        // One return is noise, not an object.
        let d = g.decide(&situation(25, 0.6, &inside[..1]));
        assert_eq!(d.action, SafetyAction::Pass);
        let d = g.decide(&situation(50, 0.6, &inside));
        assert_eq!(
            (d.action, d.reason),
            (SafetyAction::Stopped, SafetyReason::ProtectiveField)
        );
        assert_eq!(d.out, Twist2::default());
        // Clear again: held 0.5 s, then released.
        for t in (100..600).step_by(50) {
            let d = g.decide(&situation(t, 0.0, &clear));
            assert_eq!(d.reason, SafetyReason::Latched, "at {t} ms");
        }
        let d = g.decide(&situation(600, 0.0, &clear));
        assert_eq!(d.action, SafetyAction::Pass, "{d:?}");
        assert_eq!((g.stops(), g.caps()), (11, 0));
    }

    #[test]
    fn an_emergency_stop_holds_after_its_release_until_the_reset_button_is_pressed() {
        let mut g = Guard::new(SafetyParams::default()).unwrap();
        let clear = [Point2::new(5.0, 0.0)];
        let go = |g: &mut Guard, t: u64| g.decide(&situation(t, 0.0, &clear));
        assert_eq!(g.emergency(0, false, false), Latch::Clear);
        assert_eq!(go(&mut g, 0).action, SafetyAction::Pass);
        // Engaged: zero, whatever is asked; a reset pressed meanwhile does nothing.
        assert_eq!(g.emergency(50 * MS, true, false), Latch::Engaged);
        assert_eq!(g.emergency(100 * MS, true, true), Latch::Engaged);
        assert_eq!(go(&mut g, 100).reason, SafetyReason::EmergencyStop);
        // Released with the button still held: not a reset; and no time clears it.
        assert_eq!(g.emergency(150 * MS, false, true), Latch::Released);
        for t in (200..60_000).step_by(50) {
            assert_eq!(g.emergency(t * MS, false, false), Latch::Released);
            let d = go(&mut g, t);
            assert_eq!(
                (d.out, d.reason),
                (Twist2::default(), SafetyReason::EmergencyStop)
            );
        }
        // A press after the release: the truck may drive again.
        assert_eq!(g.emergency(60_000 * MS, false, true), Latch::Clear);
        assert_eq!(go(&mut g, 60_000).action, SafetyAction::Pass);
        // A report that stops coming once heard: stale, zero.
        let d = g.decide(&situation(60_500, 0.0, &clear));
        assert_eq!(d.reason, SafetyReason::Stale);
    }

    #[test]
    fn a_latched_stop_holds_while_the_motion_asked_would_drive_into_the_object() {
        let mut g = Guard::new(SafetyParams::default()).unwrap();
        // 0.3 m ahead of the front: inside the field at 1 m/s (1.3 m), outside at a crawl.
        let near = [Point2::new(0.45 + 0.3, 0.0); 3];
        g.stop_now(0, 0.0);
        let mut s = situation(50, 1.0, &near);
        s.measured = Some(Twist2::default());
        for t in (50..5_000).step_by(50) {
            s.now_ns = t * MS;
            s.scan = Some((&near, t * MS));
            s.odom_ns = Some(t * MS);
            let d = g.decide(&s);
            assert_eq!(
                (d.out, d.reason),
                (Twist2::default(), SafetyReason::Latched),
                "{t}"
            );
        }
        // Asked a motion clear of it (backing away): released after the hold.
        s.cmd = Twist2 {
            v: -0.2,
            omega: 0.0,
        };
        let mut released = None;
        for t in (5_000..6_000).step_by(50) {
            s.now_ns = t * MS;
            s.scan = Some((&near, t * MS));
            s.odom_ns = Some(t * MS);
            if g.decide(&s).out.v < 0.0 {
                released = released.or(Some(t));
            }
        }
        assert_eq!(released, Some(5_500));
    }

    #[test]
    fn commands_are_capped_to_the_limits_and_grow_no_faster_than_the_truck_can() {
        let mut g = Guard::new(SafetyParams::default()).unwrap();
        let none: [Point2; 0] = [];
        let d = g.decide(&situation(0, 0.0, &none));
        assert_eq!(d.action, SafetyAction::Pass);
        // 3 m/s asked 50 ms later: 1.0 m/s² lets it grow by 0.05 m/s.
        let d = g.decide(&situation(50, 3.0, &none));
        assert_eq!(d.reason, SafetyReason::Limit);
        assert!((d.out.v - 0.05).abs() < 1e-12, "{d:?}");
        // Braking is never held back.
        let d = g.decide(&situation(100, 0.0, &none));
        assert_eq!((d.action, d.out.v), (SafetyAction::Pass, 0.0));
        assert_eq!(grow_at_most(0.5, -0.2, 0.1), -0.1);
        assert_eq!(grow_at_most(0.5, 0.7, 0.1), 0.6);
        assert_eq!(grow_at_most(-0.5, -0.3, 0.1), -0.3);
    }

    #[test]
    fn stale_inputs_and_a_non_finite_command_give_zero() {
        let mut g = Guard::new(SafetyParams::default()).unwrap();
        let none: [Point2; 0] = [];
        let mut s = situation(1000, 0.5, &none);
        s.scan = Some((&none, 700 * MS));
        assert_eq!(g.decide(&s).reason, SafetyReason::Stale);
        let mut s = situation(1000, f64::NAN, &none);
        s.measured = None;
        assert_eq!(g.decide(&s).reason, SafetyReason::Stale);
        let mut s = situation(1000, 0.5, &none);
        s.scan = None;
        assert_eq!(g.decide(&s).action, SafetyAction::Stopped);
    }

    #[test]
    fn the_warning_field_and_a_blind_leading_edge_slow_the_truck() {
        let mut g = Guard::new(SafetyParams::default()).unwrap();
        // 0.8 m/s: protective 0.16 + 0.64 + 0.1 = 0.90 m; warning 0.8 m further.
        let ahead = [Point2::new(0.45 + 1.3, 0.0); 3];
        let mut s = situation(0, 0.8, &ahead);
        s.measured = Some(Twist2 { v: 0.3, omega: 0.0 });
        g.last = Some((0, Twist2 { v: 0.8, omega: 0.0 }));
        let d = g.decide(&s);
        assert_eq!(
            (d.action, d.reason),
            (SafetyAction::Capped, SafetyReason::WarningField),
            "{d:?}"
        );
        assert!((d.out.v - 0.3).abs() < 1e-12);
        // Reversing with a scanner that sees only ahead: slowed to the blind speed.
        let front_only = |p: Point2| p.x > 0.4;
        let none: [Point2; 0] = [];
        let mut s = situation(50, -0.5, &none);
        s.sees = Some(&front_only);
        let mut g = Guard::new(SafetyParams {
            blind_mps: 0.2,
            ..SafetyParams::default()
        })
        .unwrap();
        g.last = Some((
            0,
            Twist2 {
                v: -0.5,
                omega: 0.0,
            },
        ));
        let d = g.decide(&s);
        assert_eq!(d.reason, SafetyReason::Blind, "{d:?}");
        assert!((d.out.v + 0.2).abs() < 1e-12);
    }
}
