//! The `route` node's parameters, and the timing the executive takes from them.

use serde::Deserialize;

/// The node's parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteParams {
    /// The road map, relative to the dataflow file (`forkflow sim` gives a route scenario's
    /// own map, start and goal instead).
    #[serde(default)]
    pub map: Option<String>,
    /// The start node (name or id).
    #[serde(default)]
    pub from: Option<String>,
    /// The goal node (name or id).
    #[serde(default)]
    pub to: Option<String>,
    /// Instead of `from` and `to`: under a fleet manager, the node the forklift starts at; its
    /// orders come on the `orders` input and its progress goes out on `progress`.
    #[serde(default)]
    pub home: Option<String>,
    /// Whether the forks carry a load (the bigger footprint).
    #[serde(default)]
    pub loaded: bool,
    /// On the way: take a bin at this pick station (name or id)…
    #[serde(default)]
    pub pick: Option<String>,
    /// … and set it down at this drop station, then go on to `to`.
    #[serde(default)]
    pub drop: Option<String>,
    /// Re-send the current leg this often, s. Default 1.
    #[serde(default = "default_repeat_s")]
    pub repeat_s: f64,
    /// A leg stopped on for this long (graph time) is taken as closed and the route is planned
    /// again without it, s. Default 8 (a forklift crossing ahead has long gone by then).
    #[serde(default = "default_blocked_after_s")]
    pub blocked_after_s: f64,
}

fn default_repeat_s() -> f64 {
    1.0
}

fn default_blocked_after_s() -> f64 {
    8.0
}

/// The periods of [`RouteParams`] in the messages' clock, ns (stamps are nanoseconds of graph
/// time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Timing {
    /// [`RouteParams::repeat_s`], ns.
    pub repeat_ns: u64,
    /// [`RouteParams::blocked_after_s`], ns.
    pub blocked_after_ns: u64,
}

impl RouteParams {
    /// The periods in ns; refused unless both are positive (and finite).
    pub(crate) fn timing(&self) -> Result<Timing, String> {
        if !(self.repeat_s.is_finite() && self.repeat_s > 0.0) {
            return Err("repeat_s must be positive".into());
        }
        if !(self.blocked_after_s.is_finite() && self.blocked_after_s > 0.0) {
            return Err("blocked_after_s must be positive".into());
        }
        Ok(Timing {
            repeat_ns: (self.repeat_s * 1e9) as u64,
            blocked_after_ns: (self.blocked_after_s * 1e9) as u64,
        })
    }
}
