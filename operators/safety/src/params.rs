//! The safety layer's parameters, with the simulated truck's figures as defaults.

use forklift::Footprint;
use serde::{Deserialize, Serialize};

/// The truck's limits in one load state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Largest forward speed, m/s.
    pub max_mps: f64,
    /// Largest reverse speed, m/s.
    pub max_reverse_mps: f64,
    /// Largest yaw rate, rad/s.
    pub max_yaw_rate_rps: f64,
    /// How fast a command's speed may grow (in magnitude; braking is never held back), m/s².
    pub max_accel_mps2: f64,
    /// How fast a command's yaw rate may grow (in magnitude), rad/s².
    pub max_yaw_accel_rps2: f64,
}

impl Default for Limits {
    /// Empty forks: the simulated truck's top speed and yaw rate (1.0 m/s, 1.0 rad/s), reverse
    /// 0.5 m/s; a command may grow at twice the truck's own acceleration (1.0 m/s², 4.0 rad/s²):
    /// the tracker ramps at the truck's rate and the drive follows with a lag, so only a command
    /// that jumps (a fault) is held back.
    fn default() -> Self {
        Self {
            max_mps: 1.0,
            max_reverse_mps: 0.5,
            max_yaw_rate_rps: 1.0,
            max_accel_mps2: 1.0,
            max_yaw_accel_rps2: 4.0,
        }
    }
}

/// The tunables of the safety layer. `SafetyParams::default()` gives the documented defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyParams {
    /// From a return appearing to the drive braking, s: a scan period (50 ms), the command's
    /// tick to the bridge (50 ms) and the drive's lag (0.1 s). Default 0.20.
    pub reaction_s: f64,
    /// The deceleration the truck is sure to brake at, m/s². Default 0.5 (the simulated truck's).
    pub brake_mps2: f64,
    /// The yaw deceleration it is sure to stop a turn at, rad/s². Default 2.0.
    pub yaw_brake_rps2: f64,
    /// Added to the field in the direction of travel, m. Default 0.10.
    pub margin_m: f64,
    /// Added to the field at each side (and behind it, going forward), m: at least
    /// [`crate::field::MIN_SIDE_MARGIN_M`], the sampled sweep's slivers. Default 0.01: the stack
    /// swerves past boxes with 4–9 cm to spare, and a wider side margin stopped it there (see
    /// `docs/safety.md`).
    pub side_margin_m: f64,
    /// The warning field is the protective one driven this much longer at the current speed, s.
    /// Default 1.0.
    pub warning_s: f64,
    /// The speed while a return is inside the warning field, m/s. Default 0.3.
    pub warning_mps: f64,
    /// The speed where the scanner does not see the field's leading edge, m/s. Default 0.5.
    pub blind_mps: f64,
    /// A protective stop holds until the field has been clear this long, s. Default 0.5.
    pub hold_s: f64,
    /// A command, scan or odometry older than this is not driven on, s. Default 0.2.
    pub stale_s: f64,
    /// Returns within this of the body box are the truck's own (chassis, forks, load), m.
    /// Default 0.05.
    pub padding_m: f64,
    /// A field holds an object when at least this many returns lie in it: one noisy beam is not
    /// an object (a 0.25° scanner puts 3 beams on 4 cm at 3 m; a person's leg at 5 m gets 5).
    /// Default 3.
    pub min_returns: u32,
    /// How far the scanner's protective field may reach from the control point, m: the
    /// protective field at the top speed must fit inside it. Default 5.0.
    pub scanner_range_m: f64,
    /// The body with empty forks. Default [`Footprint::UNLOADED`].
    pub unloaded_footprint: Footprint,
    /// The body with a load. Default [`Footprint::LOADED`].
    pub loaded_footprint: Footprint,
    /// Limits with empty forks.
    pub unloaded: Limits,
    /// Limits with a load. Default 0.8 m/s, reverse 0.4 m/s, 0.8 rad/s, 0.8 m/s², 3.0 rad/s².
    pub loaded: Limits,
}

impl Default for SafetyParams {
    fn default() -> Self {
        Self {
            reaction_s: forklift::REACTION_S,
            brake_mps2: forklift::BRAKE_MPS2,
            yaw_brake_rps2: 2.0,
            margin_m: 0.10,
            side_margin_m: 0.01,
            warning_s: 1.0,
            warning_mps: 0.3,
            blind_mps: 0.5,
            hold_s: 0.5,
            stale_s: 0.2,
            padding_m: 0.05,
            min_returns: 3,
            scanner_range_m: 5.0,
            unloaded_footprint: Footprint::UNLOADED,
            loaded_footprint: Footprint::LOADED,
            unloaded: Limits::default(),
            loaded: Limits {
                max_mps: 0.8,
                max_reverse_mps: 0.4,
                max_yaw_rate_rps: 0.8,
                max_accel_mps2: 0.8,
                max_yaw_accel_rps2: 3.0,
            },
        }
    }
}

/// A [`SafetyParams`] value that cannot keep the truck safe.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// A number that must be positive (or, for margins, non-negative) and finite is not.
    #[error("`{name}` must be {rule}, got {value}")]
    Bad {
        /// The parameter.
        name: &'static str,
        /// What it must be.
        rule: &'static str,
        /// What it is.
        value: f64,
    },
    /// The protective field at the top speed reaches beyond what the scanner covers.
    #[error(
        "the protective field at {load} top speed ({speed_mps} m/s) reaches {reach_m:.2} m from the control point (braking at {brake_mps2} m/s² after {reaction_s} s, margin {margin_m} m), beyond `scanner_range_m` = {range_m} m: lower the speed or raise the braking"
    )]
    FieldTooLong {
        /// "the empty" or "the loaded".
        load: &'static str,
        /// The top speed, m/s.
        speed_mps: f64,
        /// How far the field reaches, m.
        reach_m: f64,
        /// The braking it assumes.
        brake_mps2: f64,
        /// The reaction time it assumes.
        reaction_s: f64,
        /// The margin.
        margin_m: f64,
        /// The scanner's range.
        range_m: f64,
    },
    /// The field assumes the truck stops sooner than it can: braking harder than
    /// [`forklift::BRAKE_MPS2`] or reacting faster than [`forklift::REACTION_S`].
    #[error(
        "the protective field at {load} top speed ({speed_mps} m/s) assumes the truck stands after {assumed_m:.2} m (braking at {brake_mps2} m/s² after {reaction_s} s), but it needs {needs_m:.2} m (it brakes at {truck_brake_mps2} m/s² after {truck_reaction_s} s): the field would be shorter than its braking distance"
    )]
    FieldTooShort {
        /// "the empty" or "the loaded".
        load: &'static str,
        /// The top speed, m/s.
        speed_mps: f64,
        /// The stopping distance the field assumes, m.
        assumed_m: f64,
        /// The truck's, m.
        needs_m: f64,
        /// The braking it assumes.
        brake_mps2: f64,
        /// The reaction time it assumes.
        reaction_s: f64,
        /// The truck's braking.
        truck_brake_mps2: f64,
        /// The truck's reaction time.
        truck_reaction_s: f64,
    },
    /// A footprint that is not a box.
    #[error("`{0}` must have finite, non-negative lengths and a non-empty area")]
    Footprint(&'static str),
}

impl SafetyParams {
    /// The footprint for the load state.
    pub fn footprint(&self, loaded: bool) -> Footprint {
        if loaded {
            self.loaded_footprint
        } else {
            self.unloaded_footprint
        }
    }

    /// The limits for the load state.
    pub fn limits(&self, loaded: bool) -> Limits {
        if loaded { self.loaded } else { self.unloaded }
    }

    /// How far the truck runs from `speed_mps` before it stands, m: the reaction time at that
    /// speed, then braking at `brake_mps2`.
    pub fn stopping_distance_m(&self, speed_mps: f64) -> f64 {
        let v = speed_mps.abs();
        v * self.reaction_s + v * v / (2.0 * self.brake_mps2)
    }

    /// Checks every number, and that the protective field at each load state's top speed (forward
    /// and reverse) stays within the scanner's range.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive = [
            ("brake_mps2", self.brake_mps2),
            ("yaw_brake_rps2", self.yaw_brake_rps2),
            ("hold_s", self.hold_s),
            ("stale_s", self.stale_s),
            ("scanner_range_m", self.scanner_range_m),
            ("warning_mps", self.warning_mps),
            ("blind_mps", self.blind_mps),
        ];
        let non_negative = [
            ("reaction_s", self.reaction_s),
            ("margin_m", self.margin_m),
            ("side_margin_m", self.side_margin_m),
            ("warning_s", self.warning_s),
            ("padding_m", self.padding_m),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError::Bad {
                    name,
                    rule: "finite and > 0",
                    value,
                });
            }
        }
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError::Bad {
                    name,
                    rule: "finite and >= 0",
                    value,
                });
            }
        }
        if self.min_returns == 0 {
            return Err(ParamsError::Bad {
                name: "min_returns",
                rule: "at least 1",
                value: 0.0,
            });
        }
        if self.side_margin_m < crate::field::MIN_SIDE_MARGIN_M {
            return Err(ParamsError::Bad {
                name: "side_margin_m",
                rule: "at least 0.005 (the sampled sweep's slivers)",
                value: self.side_margin_m,
            });
        }
        for (which, fp) in [
            ("unloaded_footprint", self.unloaded_footprint),
            ("loaded_footprint", self.loaded_footprint),
        ] {
            if !fp.is_valid() {
                return Err(ParamsError::Footprint(which));
            }
        }
        for (load, loaded) in [("the empty", false), ("the loaded", true)] {
            let l = self.limits(loaded);
            for (name, value) in [
                ("max_mps", l.max_mps),
                ("max_reverse_mps", l.max_reverse_mps),
                ("max_yaw_rate_rps", l.max_yaw_rate_rps),
                ("max_accel_mps2", l.max_accel_mps2),
                ("max_yaw_accel_rps2", l.max_yaw_accel_rps2),
            ] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(ParamsError::Bad {
                        name,
                        rule: "finite and >= 0",
                        value,
                    });
                }
            }
            let fp = self.footprint(loaded);
            for speed in [l.max_mps, l.max_reverse_mps] {
                let truck = SafetyParams {
                    reaction_s: forklift::REACTION_S,
                    brake_mps2: forklift::BRAKE_MPS2,
                    ..*self
                };
                let (assumed_m, needs_m) = (
                    self.stopping_distance_m(speed),
                    truck.stopping_distance_m(speed),
                );
                if assumed_m < needs_m - 1e-9 {
                    return Err(ParamsError::FieldTooShort {
                        load,
                        speed_mps: speed,
                        assumed_m,
                        needs_m,
                        brake_mps2: self.brake_mps2,
                        reaction_s: self.reaction_s,
                        truck_brake_mps2: forklift::BRAKE_MPS2,
                        truck_reaction_s: forklift::REACTION_S,
                    });
                }
            }
            for (speed, body) in [(l.max_mps, fp.front_m), (l.max_reverse_mps, fp.rear_m)] {
                let reach = body + self.stopping_distance_m(speed) + self.margin_m;
                if reach > self.scanner_range_m {
                    return Err(ParamsError::FieldTooLong {
                        load,
                        speed_mps: speed,
                        reach_m: reach,
                        brake_mps2: self.brake_mps2,
                        reaction_s: self.reaction_s,
                        margin_m: self.margin_m,
                        range_m: self.scanner_range_m,
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_hold_and_the_stopping_distance_is_the_hand_figure() {
        let p = SafetyParams::default();
        assert_eq!(p.validate(), Ok(()));
        // 1 m/s: 0.2 s of reaction (0.2 m), then 1² / (2 · 0.5) = 1.0 m of braking.
        assert!((p.stopping_distance_m(1.0) - 1.2).abs() < 1e-12);
        assert!((p.stopping_distance_m(-0.5) - (0.1 + 0.25)).abs() < 1e-12);
    }

    #[test]
    fn a_field_longer_than_the_scanner_sees_is_refused() {
        // Braking at 0.1 m/s²: 1 m/s needs 5.2 m, beyond 5 m.
        let p = SafetyParams {
            brake_mps2: 0.1,
            ..SafetyParams::default()
        };
        let e = p.validate().unwrap_err();
        assert!(matches!(e, ParamsError::FieldTooLong { .. }), "{e}");
        assert!(e.to_string().contains("scanner_range_m"), "{e}");
        let p = SafetyParams {
            hold_s: -1.0,
            ..SafetyParams::default()
        };
        assert!(p.validate().unwrap_err().to_string().contains("hold_s"));
    }

    #[test]
    fn a_field_shorter_than_the_trucks_braking_distance_is_refused() {
        // Braking at 1.0 m/s² from 1 m/s: 0.2 + 0.5 = 0.7 m assumed; the truck needs 1.2 m.
        let p = SafetyParams {
            brake_mps2: 1.0,
            ..SafetyParams::default()
        };
        let e = p.validate().unwrap_err();
        assert!(
            e.to_string().contains(
                "stands after 0.70 m (braking at 1 m/s² after 0.2 s), but it needs 1.20 m"
            ),
            "{e}"
        );
        // Reacting in 0.1 s: 0.1 + 1.0 = 1.1 m < 1.2 m.
        let p = SafetyParams {
            reaction_s: 0.1,
            ..SafetyParams::default()
        };
        assert!(matches!(
            p.validate(),
            Err(ParamsError::FieldTooShort { .. })
        ));
        // Softer braking and a slower reaction only lengthen the field: taken.
        let p = SafetyParams {
            brake_mps2: 0.4,
            reaction_s: 0.3,
            ..SafetyParams::default()
        };
        assert_eq!(p.validate(), Ok(()));
    }
}
