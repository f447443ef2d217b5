//! The forks: how high they carry a bin and how fast they travel. The drive controller (over
//! CAN) and the simulated forklift move them alike, so a rehearsal lasts as long as the truck.

/// The forks carry a bin this high above their lowest position, m: lifted to it, they take the
/// bin; lowered to the bottom, they set it down.
pub const CARRY_HEIGHT_M: f64 = 0.10;

/// The forks travel at this speed, up or down, m/s.
pub const SPEED_MPS: f64 = 0.2;
