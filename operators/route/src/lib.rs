//! The global level of the navigation (the paper's section 1.1, Figure 2): the factory's road
//! network as a directed graph read from GeoJSON ([`RoadMap`], laid out like a Nav2 route-server
//! graph), shortest routes on it ([`Router`]: A*, cost = length / speed limit + penalties,
//! blocked edges avoided on request), and each route turned into the legs and missions the local
//! stack (FSM, costmap, planner, tracker) already drives: one corridor per edge, a turn in place
//! where the heading changes at a node.
#![warn(missing_docs)]

pub mod generate;
pub mod landmarks;
pub mod map;
pub mod operator;
pub mod orders;
pub mod route;

pub use landmarks::Landmarks;
pub use map::{
    Arc, DEFAULT_SPEED_MPS, DOOR_PENALTY_S, Edge, EdgeIx, Node, NodeIx, RoadMap, Station,
    StationKind, UnknownNode, min_corridor_width_m, turn_radius_m,
};
pub use route::{Leg, ROTATE_ABOVE_RAD, Route, RouteError, Router, joined_line};
