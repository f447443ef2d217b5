//! Fleet orders as messages: what comes off the network is checked against the map before the
//! forklift drives it.

use msgs::{FleetOrders, Header, NO_TASK};
use roadmap::RoadMap;
use roadmap::orders::{Orders, Task};

fn factory() -> RoadMap {
    RoadMap::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../maps/factory.geojson"
    ))
    .unwrap_or_else(|e| panic!("{e}"))
}

/// store_x → store_a (pick) → store_x → store_door, as the map's indices.
fn orders(map: &RoadMap) -> Orders {
    let n = |k: &str| map.find(k).unwrap_or_else(|e| panic!("{e}"));
    let nodes = vec![n("store_x"), n("store_a"), n("store_x"), n("store_door")];
    let edges = nodes
        .windows(2)
        .map(|w| {
            (0..map.edges.len())
                .find(|&e| map.edges[e].from == w[0] && map.edges[e].to == w[1])
                .expect("an edge")
        })
        .collect();
    Orders {
        grant: 7,
        nodes,
        edges,
        tasks: vec![(1, Task::Pick)],
        limit_m: 6.5,
    }
}

#[test]
fn orders_go_through_a_message_and_back_unchanged() {
    let map = factory();
    let o = orders(&map);
    let m = o.to_msg(Header::default()).expect("fits");
    assert_eq!(
        (m.pick_at, m.drop_at, m.nodes.len(), m.edges.len()),
        (1, NO_TASK, 4, 3)
    );
    assert_eq!(Orders::from_msg(&map, &m), Ok(o));
}

#[test]
fn orders_that_do_not_fit_the_map_are_refused() {
    let map = factory();
    let good = orders(&map).to_msg(Header::default()).expect("fits");
    let refused = |f: &dyn Fn(&mut FleetOrders)| {
        let mut m = good.clone();
        f(&mut m);
        Orders::from_msg(&map, &m).expect_err("accepted")
    };
    assert!(refused(&|m| m.nodes[2] = 999).contains("no node 999"));
    assert!(refused(&|m| m.edges[1] = m.edges[0]).contains("does not join path nodes 1 and 2"));
    assert!(refused(&|m| m.edges[1] = 9999).contains("edge 9999"));
    assert!(
        refused(&|m| {
            let _ = m.edges.resize(2, 0);
        })
        .contains("4 nodes for 2 edges")
    );
    // store_x is no station; store_a is a pick station, not a drop one.
    assert!(refused(&|m| m.pick_at = 0).contains("path node 0 is not a Pick station"));
    assert!(refused(&|m| m.drop_at = 1).contains("path node 1 is not a Drop station"));
    assert!(refused(&|m| m.pick_at = 40).contains("path node 40"));
    assert!(refused(&|m| m.limit_m = f64::NAN).contains("limit"));
}

/// A `route` node given its orders on the `orders` input drives them: the first leg goes out
/// as a mission cut at the limit, and its progress comes back on `progress`.
#[test]
fn a_route_node_drives_orders_that_come_as_messages() {
    use msgs::{Frame, MsgRef, Odometry, Pose2};
    use route::operator::SPEC;
    let map = factory();
    let o = orders(&map);
    let p: route::operator::RouteParams =
        serde_json::from_value(serde_json::json!({ "home": "store_x" })).expect("params");
    let mut op = route::operator::for_route(map.clone(), "store_x", "store_x", &p).expect("op");
    let mut out = SPEC.outputs();
    let m = o.to_msg(Header::default()).expect("fits");
    op.on_input(SPEC.input_id("orders"), MsgRef::FleetOrders(&m), &mut out)
        .expect("orders");
    let here = map.nodes[o.nodes[0]].position;
    let pose = Odometry {
        header: Header::new(1_000_000, 0, Frame::Map),
        pose: Pose2::new(here.x, here.y, std::f64::consts::PI),
        ..Default::default()
    };
    op.on_input(SPEC.input_id("pose"), MsgRef::Odometry(&pose), &mut out)
        .expect("pose");
    let sent: Vec<(String, msgs::Msg)> = out.drain().map(|(k, m)| (k.to_string(), m)).collect();
    let mission = sent
        .iter()
        .find_map(|(k, m)| match (k.as_str(), m.as_ref()) {
            ("mission", MsgRef::Mission(m)) => Some(*m),
            _ => None,
        })
        .expect("a mission");
    // The first leg is the 4 m to store_a, within the 6.5 m granted: it ends at the station.
    let a = map.nodes[o.nodes[1]].position;
    assert!(mission.goal.dist(a) < 1e-9, "{:?}", mission.goal);
    let progress = sent
        .iter()
        .find_map(|(k, m)| match (k.as_str(), m.as_ref()) {
            ("progress", MsgRef::FleetProgress(p)) => Some(*p),
            _ => None,
        })
        .expect("progress");
    assert_eq!((progress.grant, progress.done), (7, 0));
    assert!(progress.along_m.abs() < 1e-9);
    // The same grant with 2.5 m granted: the leg's goal moves back to 2.5 m along it (a new
    // mission id), 1.5 m short of the station.
    let mut m2 = m.clone();
    m2.limit_m = 2.5;
    op.on_input(SPEC.input_id("orders"), MsgRef::FleetOrders(&m2), &mut out)
        .expect("orders");
    op.on_input(SPEC.input_id("pose"), MsgRef::Odometry(&pose), &mut out)
        .expect("pose");
    let cut = out
        .drain()
        .find_map(|(k, m)| match (k, m.as_ref()) {
            ("mission", MsgRef::Mission(m)) => Some(*m),
            _ => None,
        })
        .expect("a new mission");
    assert_ne!(cut.id, mission.id);
    assert!(
        cut.goal.dist(msgs::Point2::new(here.x - 2.5, here.y)) < 1e-9,
        "{:?}",
        cut.goal
    );
}
