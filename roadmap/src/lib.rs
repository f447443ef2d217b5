//! The factory's road network, as every part of forkflow that needs it sees it (the global level
//! of the navigation: the paper's section 1.1, Figure 2): the directed graph read from GeoJSON
//! ([`RoadMap`], laid out like a Nav2 route-server graph, every refusal located), shortest
//! routes on it ([`Router`]: A*, cost = length / speed limit + penalties, blocked edges avoided
//! on request, ALT [`Landmarks`]), each route as the legs and missions the local stack drives
//! (one corridor per edge, a turn in place where the heading changes at a node), generated
//! factory grids for tests and benchmarks, and a fleet manager's [`orders`] to one forklift.
//!
//! The `route` operator drives these routes; the fleet manager plans on them; the simulator
//! builds a route scenario's world from the map. None of them owns it.
#![warn(missing_docs)]

pub mod generate;
pub mod landmarks;
pub mod map;
pub mod orders;
pub mod route;

pub use landmarks::Landmarks;
pub use map::{
    Arc, DEFAULT_SPEED_MPS, DOOR_PENALTY_S, Edge, EdgeIx, MAX_EDGE_POINTS, Node, NodeIx, RoadMap,
    Station, StationKind, UnknownNode, min_corridor_width_m, turn_radius_m,
};
pub use route::{Leg, ROTATE_ABOVE_RAD, Route, RouteError, Router, joined_line, route_line};
