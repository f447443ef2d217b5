//! Localization against a map of the site: the forklift's map pose from its 2D laser scans and
//! its drifting wheel odometry.
//!
//! The paper's stack (Lucet, Lucazeau and Chemin) takes the map pose as given — section 4.2.1
//! tunes the tracker on wheel odometry alone, and section 1.1 leaves the map pose to SLAM on a
//! pre-existing map. This crate supplies it on that map:
//!
//! - [`map`]: the map as Nav2's `map_server` reads and writes it (YAML + PGM, `trinary`,
//!   `scale`, `raw`), every refusal located; and line segments (walls, box edges) rasterised
//!   into a map, to export a simulated world ([`map::export`]);
//! - [`LikelihoodField`]: the distance of every cell to the nearest obstacle (the exact EDT of
//!   the costmap's inflation layer, [`forklift::edt`]) as a Gaussian likelihood, computed once;
//! - [`Matcher`]: correlative scan matching over a window of `(x, y, θ)` around a prediction,
//!   by branch and bound over a max-pooled pyramid of the field, with a brute-force twin as its
//!   oracle; a pose, a covariance from the score distribution and a quality in `[0, 1]`;
//! - [`Localizer`]: odometry predicts, the match corrects (a Kalman blend, gated), and a state
//!   machine says [`State::Tracking`] or [`State::Lost`] and why ([`Status`]);
//! - [`operator`]: the dataflow operator `localization` (`scan` + `odom` (+ `mission`) →
//!   `pose`), which only converts messages.
//!
//! Everything but [`map::load`], [`map::write`] and [`map::export`] is pure computation: no
//! clock, no I/O; time comes from the messages' stamps.
#![warn(missing_docs)]

mod field;
mod localizer;
pub mod map;
mod matcher;
pub mod odometry;
pub mod operator;

pub use field::{LIKELIHOOD_ONE, LikelihoodField, SigmaError};
pub use localizer::{
    Correction, Counts, FilterParams, FilterParamsError, Localizer, Reason, ScanOutcome, State,
    Status, start_of_mission,
};
pub use map::{MapError, OccupancyMap};
pub use matcher::{
    Covariance, MatchError, MatchResult, Matcher, MatcherParams, MatcherParamsError, SearchWindow,
    scan_points,
};
