//! The local costmap of section 2.1 of the paper: obstacle, corridor and inflation layers.
//!
//! A [`Costmap`] is a rolling window centred on the robot (10 m × 10 m at 0.05 m by default,
//! [`CostmapParams`]). Its cells are world-aligned: the origin is always a whole number of cells,
//! so when the robot moves the remembered obstacles shift by whole cells and keep their world
//! position, and what leaves the window is dropped. Each [`Costmap::update`] ([`UpdateInput`]):
//!
//! 1. rolls the window to the robot;
//! 2. **obstacle layer** — clears the cells crossed by every lidar beam, with an exact grid
//!    traversal (Amanatides–Woo): from the sensor to each hit, the hit's cell excluded, and to
//!    each free endpoint (a beam that saw nothing), its cell included; clearing stops at
//!    `clear_range_m`. Then it marks the hits within `mark_range_m` [`LETHAL`]. Clearing before
//!    marking (costmap_2d's order) keeps a beam that grazes a wall from erasing it. A cell keeps
//!    its state until a beam changes it or the window rolls past it: an obstacle that moved
//!    disappears as soon as a beam sees through its old place (there is no time decay: no clock
//!    here);
//! 3. **corridor layer** — the corridor's virtual walls: every cell whose centre is farther than
//!    `width_m / 2` from the centre line is [`LETHAL`]. The line's ends are open (see
//!    [`distance_to_centre_line`]);
//! 4. **inflation layer** — the exact Euclidean distance `d` from each cell centre to the nearest
//!    lethal cell centre of either layer ([`edt`]: Felzenszwalb–Huttenlocher, linear time), and
//!    the cost eq. (1) of it ([`msgs::cost::Inflation`], which the grid carries) with the radius
//!    `r` of the load state. Eq. (1) saturates at `cost_max − 1 = 254` for `d ≤ r`; as in
//!    costmap_2d the lethal cell itself is [`LETHAL`] (254), `0 < d ≤ r` is [`INSCRIBED`] (253) and the rest is eq. (1) capped at 252.
//!    Section 2.2 takes `r` between the inscribed and circumscribed radii, covering the robot's
//!    width (0.40 m for the 0.80 m wide forklift); with a load the footprint, and `r`, grow.
//!
//! As in Nav2's costmap_2d, the layers work in two passes: each grows the dirty bounds (the cells
//! whose lethal state may have changed), then the master lethal mask is rewritten in those bounds.
//! Eq. (1) reaches `r + ln(254)/factor` ≈ 5.9 m, more than half the window, so any change can move
//! costs anywhere: when the mask changed the distance transform runs on the whole window (it is
//! linear), and when it did not (nothing moved, or the load state alone switched) it is skipped.
//! The result always equals a recompute from scratch.
//!
//! [`Costmap::grid`] is the master [`msgs::CostGrid`]; [`Costmap::distance_m`] the distance field.
//! The ray walks through a grid are [`forklift::raytrace`]'s.
//!
//! Everything here is pure computation: no clock, no I/O.
//!
//! [`LETHAL`]: msgs::cost::LETHAL
//! [`INSCRIBED`]: msgs::cost::INSCRIBED
#![warn(missing_docs)]

mod corridor;
mod costmap;
/// The exact distance transform, shared with localization's likelihood field.
pub use forklift::edt;
mod grid;
mod inflation;
mod obstacle;
pub mod operator;
mod params;

pub use corridor::distance_to_centre_line;
pub use costmap::{Costmap, InputError, UpdateInput, UpdateStats};
pub use params::{CostmapParams, ParamsError};
