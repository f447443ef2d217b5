//! The tunables of the state machine.

use msgs::cost;
use serde::{Deserialize, Serialize};

/// The tunables of the navigation FSM. `FsmParams::default()` gives the documented defaults.
///
/// Times are seconds of the messages' clock (the stamps), never of a wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FsmParams {
    /// The control point is at the goal within this distance, m. Default 0.20 m: the
    /// simulator's success radius is 0.30 m, the rest is the margin for stopping.
    pub goal_tolerance_m: f64,
    /// When set, arriving also needs the forward speed at or below this, m/s. Default none: the
    /// tracker's speed law slows towards the goal, and a goal entered at speed still counts.
    pub arrival_max_speed_mps: Option<f64>,
    /// A new mission starts with a turn in place (Rotate) when the heading error to the
    /// corridor exceeds this, rad; otherwise it goes straight to Move and the tracker absorbs
    /// the error. Default 0.20 rad (≈ 11.5°): well inside the small-angle range for which the
    /// footprint constraints of eq. (4) are linearised.
    pub rotate_above_rad: f64,
    /// Rotate hands over to Move once the heading error is at most this, rad. Default 0.05 rad
    /// (≈ 3°). Must not exceed `rotate_above_rad` (hysteresis).
    pub aligned_within_rad: f64,
    /// Proportional gain of the turn in place, 1/s: `ω = gain · heading error`. Default 1.5.
    pub rotate_gain_per_s: f64,
    /// Largest yaw rate of the turn in place, rad/s. Default 0.5 rad/s: the fork tips, 0.92 m
    /// behind the control point, then sweep at under 0.5 m/s.
    pub rotate_max_rps: f64,
    /// Smallest yaw rate of the turn in place while not aligned, rad/s, so the last degrees are
    /// not crawled through a drive's dead band. Default 0.05 rad/s.
    pub rotate_min_rps: f64,
    /// Move switches to Avoid when the corridor centre is blocked at most this far ahead of the
    /// control point, m (along the centre line). Default 3.0 m: the CLMPC's 2 m horizon plus a
    /// metre for the planner to swerve.
    pub look_ahead_m: f64,
    /// Avoid (and Stop) count the way as clear only when nothing blocks the centre up to this
    /// far ahead, m. Default 4.0 m. Must be at least `look_ahead_m`: the extra metre is a
    /// spatial hysteresis, so an obstacle near the look-ahead does not toggle Move and Avoid.
    pub clear_look_ahead_m: f64,
    /// The stretch of centre line behind the control point that must also be clear before
    /// leaving Avoid, m, so the forks and the load have passed the obstacle before the tracker
    /// steers back to the centre. Default 1.2 m (loaded rear overhang 1.10 m plus margin).
    pub look_behind_m: f64,
    /// Avoid (or Stop) returns to Move once the way has been clear for this long, s. Default
    /// 1.0 s.
    pub clear_hold_s: f64,
    /// … or once the robot has travelled this far with the way clear, m, whichever comes
    /// first. Default 1.0 m.
    pub clear_hold_m: f64,
    /// Stop resumes Avoid once the planner has reported a path for this long, s. Default 1.0 s.
    pub resume_hold_s: f64,
    /// Avoid stops when the planner has reported nothing (fresh) for this long, s. Default 2.0 s.
    pub plan_timeout_s: f64,
    /// When set, a Stop that lasts this long gives the mission up, s: the state stays Stop,
    /// nothing moves and the planner is no longer asked, until a new mission. Default none.
    pub give_up_after_s: Option<f64>,
    /// A costmap cell at or above this cost blocks the centre line ([`crate::path_ahead`]);
    /// unknown cells ([`cost::UNKNOWN`]) never do. Default [`cost::INSCRIBED`] (253): the
    /// control point there would put the inscribed footprint on an obstacle.
    pub blocking_cost: u8,
    /// A fork command (from the mission source's `forks`) keeps the machine in Forks for this
    /// long after its stamp, s: the mission source repeats it every tick while the forks work.
    /// Default 0.25 s (5 ticks at 20 Hz).
    pub forks_hold_s: f64,
    /// Backing out (Recover) starts once the tracker has safety-stopped this many times in a
    /// row within [`FsmParams::stall_radius_m`] of one place: each time the planner had a path
    /// and the forklift could not start along it (the QP has no solution from where it
    /// stands). Default 2.
    pub recover_after_stalls: u32,
    /// Safety stops this close to the first of a row count as one place, m. Default 0.3 m.
    pub stall_radius_m: f64,
    /// Backing out also starts once the planner has said "start cell blocked" (the forklift
    /// is too close to something to plan from where it stands) for this long in Stop, s.
    /// Default 2.0 s. A planner that finds no way ahead (the aisle is closed) is waited out,
    /// not backed out of (Figure 15).
    pub recover_after_s: f64,
    /// A back-out that has not ended by then ends, s. Default 20 s.
    pub recover_timeout_s: f64,
    /// Back-outs per mission; once they are used up, the next time the forklift is stuck it
    /// stays stopped, says so, and waits for the planner to find a way (set
    /// [`FsmParams::give_up_after_s`] to give the mission up instead). 0 turns backing out
    /// off. Default 3.
    pub max_recoveries: u32,
    /// A path the planner can only start on with a turn in place ([`msgs::Path::turn_first`]:
    /// from a standing forklift, where no arc fits — a gap met at an angle) is turned into
    /// first (Rotate, then Avoid on the path). `false`: the path is followed as it is (the
    /// tracker arcs, or safety-stops). Default `true`.
    pub turn_first: bool,
    /// A turn in place towards a path that has not ended by then ends in Stop, s (the safety
    /// layer holds the truck, say). Default 15 s: 90° at the default rates takes about 4 s.
    pub turn_timeout_s: f64,
}

impl Default for FsmParams {
    fn default() -> Self {
        Self {
            goal_tolerance_m: 0.20,
            arrival_max_speed_mps: None,
            rotate_above_rad: 0.20,
            aligned_within_rad: 0.05,
            rotate_gain_per_s: 1.5,
            rotate_max_rps: 0.5,
            rotate_min_rps: 0.05,
            look_ahead_m: 3.0,
            clear_look_ahead_m: 4.0,
            look_behind_m: 1.2,
            clear_hold_s: 1.0,
            clear_hold_m: 1.0,
            resume_hold_s: 1.0,
            plan_timeout_s: 2.0,
            give_up_after_s: None,
            blocking_cost: cost::INSCRIBED,
            forks_hold_s: 0.25,
            recover_after_stalls: 2,
            stall_radius_m: 0.3,
            recover_after_s: 2.0,
            recover_timeout_s: 20.0,
            max_recoveries: 3,
            turn_first: true,
            turn_timeout_s: 15.0,
        }
    }
}

/// A [`FsmParams`] value that cannot work: the field and what it must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{field} must be {expected}")]
pub struct ParamsError {
    /// The field's name.
    pub field: &'static str,
    /// What it must be.
    pub expected: &'static str,
}

impl FsmParams {
    /// Checks every field; [`crate::Fsm::new`] calls this.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let err = |field, expected| Err(ParamsError { field, expected });
        let positive = [
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("rotate_above_rad", self.rotate_above_rad),
            ("aligned_within_rad", self.aligned_within_rad),
            ("rotate_gain_per_s", self.rotate_gain_per_s),
            ("rotate_max_rps", self.rotate_max_rps),
            ("look_ahead_m", self.look_ahead_m),
            ("clear_look_ahead_m", self.clear_look_ahead_m),
            ("clear_hold_s", self.clear_hold_s),
            ("clear_hold_m", self.clear_hold_m),
            ("resume_hold_s", self.resume_hold_s),
            ("plan_timeout_s", self.plan_timeout_s),
            ("forks_hold_s", self.forks_hold_s),
            ("stall_radius_m", self.stall_radius_m),
            ("recover_after_s", self.recover_after_s),
            ("recover_timeout_s", self.recover_timeout_s),
            ("turn_timeout_s", self.turn_timeout_s),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return err(field, "finite and > 0");
            }
        }
        let non_negative = [
            ("rotate_min_rps", self.rotate_min_rps),
            ("look_behind_m", self.look_behind_m),
            (
                "arrival_max_speed_mps",
                self.arrival_max_speed_mps.unwrap_or(0.0),
            ),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return err(field, "finite and >= 0");
            }
        }
        if let Some(v) = self.give_up_after_s
            && !(v.is_finite() && v > 0.0)
        {
            return err("give_up_after_s", "finite and > 0");
        }
        if self.aligned_within_rad > self.rotate_above_rad {
            return err("aligned_within_rad", "at most rotate_above_rad");
        }
        if self.rotate_min_rps > self.rotate_max_rps {
            return err("rotate_min_rps", "at most rotate_max_rps");
        }
        if self.clear_look_ahead_m < self.look_ahead_m {
            return err("clear_look_ahead_m", "at least look_ahead_m");
        }
        if self.recover_after_stalls == 0 {
            return err("recover_after_stalls", "at least 1");
        }
        if self.blocking_cost == 0 {
            return err("blocking_cost", "above 0 (free space cannot block)");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        assert_eq!(FsmParams::default().validate(), Ok(()));
    }

    #[test]
    fn refusals_name_the_field() {
        let p = FsmParams {
            goal_tolerance_m: f64::NAN,
            ..FsmParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "goal_tolerance_m");
        let p = FsmParams {
            aligned_within_rad: 0.5,
            ..FsmParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "aligned_within_rad");
        let p = FsmParams {
            clear_look_ahead_m: 2.0,
            ..FsmParams::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "clear_look_ahead_m must be at least look_ahead_m"
        );
        let p = FsmParams {
            give_up_after_s: Some(0.0),
            ..FsmParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "give_up_after_s");
        let p = FsmParams {
            arrival_max_speed_mps: Some(-1.0),
            ..FsmParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "arrival_max_speed_mps");
    }
}
