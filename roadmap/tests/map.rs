//! The shipped factory map, and every refusal of a bad map, located.

use config::Source;
use roadmap::{RoadMap, Router, StationKind, min_corridor_width_m};

fn factory_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../maps/factory.geojson"
    ))
    .unwrap()
}

fn factory() -> RoadMap {
    RoadMap::from_source(&Source::new("factory.geojson", factory_text()))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The 1-based line and column where the `nth` occurrence of `needle` starts in `text`.
fn line_col(text: &str, needle: &str, nth: usize) -> (u32, u32) {
    let at = text
        .match_indices(needle)
        .nth(nth)
        .unwrap_or_else(|| panic!("`{needle}` #{nth} not in the text"))
        .0;
    let before = &text[..at];
    let line = before.matches('\n').count() as u32 + 1;
    let col = (at - before.rfind('\n').map_or(0, |i| i + 1)) as u32 + 1;
    (line, col)
}

/// Loads `text`, expects refusals, and returns the first.
fn refuse_first(text: &str) -> config::Diagnostic {
    RoadMap::from_source(&Source::new("bad.geojson", text))
        .expect_err("the map was accepted")
        .0[0]
        .clone()
}

/// Loads `text`, expects exactly one refusal, and returns it.
fn refuse(text: &str) -> config::Diagnostic {
    let e =
        RoadMap::from_source(&Source::new("bad.geojson", text)).expect_err("the map was accepted");
    assert_eq!(e.0.len(), 1, "{e}");
    e.0[0].clone()
}

#[test]
fn the_factory_map_has_its_store_presses_doors_and_both_kinds_of_corridor() {
    let m = factory();
    assert_eq!(m.nodes.len(), 15);
    // 14 two-way corridors (two of them parking spurs) and one one-way service lane.
    assert_eq!(m.edges.len(), 29);
    let picks: Vec<_> = m
        .nodes
        .iter()
        .filter(|n| n.station.is_some_and(|s| s.kind == StationKind::Pick))
        .map(|n| n.label())
        .collect();
    let drops: Vec<_> = m
        .nodes
        .iter()
        .filter(|n| n.station.is_some_and(|s| s.kind == StationKind::Drop))
        .map(|n| n.label())
        .collect();
    assert_eq!(picks, ["store_a", "store_b"]);
    assert_eq!(drops, ["press_1", "press_2"]);
    let doors: std::collections::BTreeSet<_> =
        m.edges.iter().filter_map(|e| e.door.clone()).collect();
    assert_eq!(
        doors.into_iter().collect::<Vec<_>>(),
        ["hall_door", "store_door"]
    );
    assert!(m.edges.iter().any(|e| e.lanes == 1) && m.edges.iter().any(|e| e.lanes == 2));
    assert!(m.edges.iter().all(|e| e.width_m >= min_corridor_width_m()));
    assert!(m.nodes.iter().filter(|n| n.holding).count() >= 3);
    // The one-way lane has no twin; the others do, each the reverse of the other.
    let lane = m.edges_by_id(112).collect::<Vec<_>>();
    assert_eq!(lane.len(), 1);
    assert_eq!(m.edges[lane[0]].twin, None);
    for (i, e) in m.edges.iter().enumerate() {
        if let Some(t) = e.twin {
            assert_eq!(m.edges[t].twin, Some(i));
            assert_eq!((m.edges[t].from, m.edges[t].to), (e.to, e.from));
        }
    }
    // The service lane's length follows its line: 4 + 7 + 4 m.
    assert!((m.edges[lane[0]].length_m - 15.0).abs() < 1e-9);
}

#[test]
fn a_route_from_the_store_to_a_press_and_around_a_closed_corridor() {
    let m = factory();
    let mut r = Router::new();
    let (a, b) = (m.find("store_a").unwrap(), m.find("press_2").unwrap());
    let route = r.route(&m, a, b, |_| false).unwrap();
    let names: Vec<String> = route.nodes.iter().map(|&n| m.nodes[n].label()).collect();
    assert_eq!(
        names,
        [
            "store_a",
            "store_x",
            "store_door",
            "j_store",
            "j_hall",
            "j_press1",
            "j_press2",
            "h_press2",
            "press_2"
        ]
    );
    // Length by hand: 4 + 5 + 6 + 15 + 15 + 15 + 6 + 5 = 71 m.
    assert!((route.length_m - 71.0).abs() < 1e-9, "{}", route.length_m);
    // Time: 4/0.5 + 5/0.6 + 6/0.8 + 45/1.5 + 6/0.8 + 5/0.5; plus both doors, 8 s each.
    let drive = 8.0 + 5.0 / 0.6 + 7.5 + 30.0 + 7.5 + 10.0;
    assert!((route.drive_s - drive).abs() < 1e-9, "{}", route.drive_s);
    assert!(
        (route.cost_s - (drive + 16.0)).abs() < 1e-9,
        "{}",
        route.cost_s
    );
    // Turns: left out of store_a's spur is the first leg (none); at store_x a right angle
    // (heading +x → −y: −π/2), … at j_press2 into the press spur (+x → −y).
    let legs = route.legs(&m);
    assert_eq!(legs[0].turn_rad, 0.0);
    assert!(
        (legs[1].turn_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-9,
        "{}",
        legs[1].turn_rad
    );
    assert!(legs[1].rotate && !legs[2].rotate && legs[6].rotate);
    // Each leg is a mission on the edge's corridor, to its end node, at its speed limit.
    let missions = route.missions(&m, msgs::Header::default(), 10, true);
    assert_eq!(missions.len(), 8);
    assert_eq!(missions[3].id, 13);
    assert_eq!(
        missions[3].goal,
        m.nodes[m.find("j_hall").unwrap()].position
    );
    assert_eq!(missions[3].cruise_mps, 1.5);
    assert!(missions.iter().all(|x| x.loaded));

    // The main aisle between the presses closed: round by the one-way service lane.
    let closed: Vec<usize> = m.edges_by_id(102).collect();
    let around = r.route(&m, a, b, |e| closed.contains(&e)).unwrap();
    let names: Vec<String> = around.nodes.iter().map(|&n| m.nodes[n].label()).collect();
    assert_eq!(&names[5..], ["j_press1", "h_press1", "h_press2", "press_2"]);
    // The lane is one way: from press_2 back, with the aisle closed, there is no way.
    assert_eq!(
        r.route(&m, b, a, |e| closed.contains(&e)),
        Err(roadmap::RouteError::Unreachable)
    );
    // By id as well as by name; an unknown node is named in the error.
    assert_eq!(m.find("6"), Ok(a));
    assert!(
        m.find("press_9")
            .unwrap_err()
            .to_string()
            .contains("press_9")
    );
}

#[test]
fn every_bad_map_is_refused_where_it_is_wrong() {
    let good = factory_text();

    // An edge naming a missing node: at the value of `endid`.
    let text = good.replacen("\"endid\": 11,", "\"endid\": 77,", 1);
    let d = refuse(&text);
    assert!(d.message.contains("`endid` 77 names no node"), "{d}");
    assert_eq!((d.line, d.column), {
        let (l, c) = line_col(&text, "\"endid\": 77", 0);
        (l, c + "\"endid\": ".len() as u32)
    });

    // An edge line with as many points as a corridor holds (one more than an edge may have, so
    // that a station's undocking line fits): at the edge.
    let pts: Vec<String> = (0..=63)
        .map(|k| format!("[{}, 15.0]", 5.0 + 15.0 * k as f64 / 63.0))
        .collect();
    let text = good.replacen(
        "[\n            [\n              5.0,\n              15.0\n            ],\n            [\n              20.0,\n              15.0\n            ]\n          ]",
        &format!("[{}]", pts.join(", ")),
        1,
    );
    assert_ne!(text, good, "the fixture did not apply");
    let d = refuse(&text);
    assert!(
        d.message
            .contains("edge 100: at most 63 points in a corridor's line, it has 64"),
        "{d}"
    );

    // A corridor narrower than the loaded forklift: at its width.
    let text = good.replacen("\"width\": 1.8,", "\"width\": 1.1,", 1);
    let d = refuse(&text);
    assert!(
        d.message
            .contains("narrower than the loaded forklift needs (1.30 m"),
        "{d}"
    );
    let (l, c) = line_col(&text, "\"width\": 1.1", 0);
    assert_eq!((d.line, d.column), (l, c + "\"width\": ".len() as u32));

    // A station with no pose: at the station.
    let text = good.replacen(
        "\"kind\": \"pick\",\n            \"pose\": [\n              0.6,\n              26.0,\n              3.141592653589793\n            ]",
        "\"kind\": \"pick\"",
        1,
    );
    assert_ne!(text, good, "the fixture did not apply");
    let d = refuse(&text);
    assert!(d.message.contains("a station needs the `pose`"), "{d}");
    assert_eq!(d.line, line_col(&text, "\"station\": {", 0).0);

    // A drop station's pose 0.3 m short of the press's end wall: the loaded forklift's front
    // with its clearance would leave the spur (it ends 0.8 m past press_1): at the node.
    let text = good.replacen(
        "              35.0,\n              3.9,",
        "              35.0,\n              3.5,",
        1,
    );
    assert_ne!(text, good, "the fixture did not apply");
    let d = refuse(&text);
    assert!(
        d.message.contains(
            "at the station's pose the loaded forklift, with 0.20 m all round, leaves its corridors"
        ),
        "{d}"
    );
    assert_eq!(d.line, line_col(&text, "\"id\": 9,", 0).0, "{d}");

    // A node id used twice: at the second (and the charger's corridor now names no node).
    let text = good.replacen("\"id\": 12,", "\"id\": 3,", 1);
    let e = RoadMap::from_source(&Source::new("bad.geojson", text.as_str())).unwrap_err();
    let d = &e.0[0];
    assert!(
        d.message.contains("node id 3 is used twice (first at line"),
        "{e}"
    );
    assert_eq!(d.line, line_col(&text, "\"id\": 3,", 1).0);
    assert!(e.0[1].message.contains("`endid` 12 names no node"), "{e}");

    // An edge whose line does not start at its start node (the service lane moved to start at
    // press_1, 5 m from where its line begins).
    let text = good.replacen(
        "\"startid\": 8,\n        \"endid\": 10",
        "\"startid\": 9,\n        \"endid\": 10",
        1,
    );
    assert_ne!(text, good, "the fixture did not apply");
    let d = refuse(&text);
    assert!(
        d.message
            .contains("edge 112: its line must run from node 9 to node 10"),
        "{d}"
    );

    // Not a FeatureCollection; a JSON syntax error; a geometry that is neither node nor edge.
    let d = refuse(&good.replacen("\"FeatureCollection\"", "\"Feature\"", 1));
    assert!(d.message.contains("not a `Feature`"), "{d}");
    assert_eq!(d.line, 2);
    let d = refuse(&good.replacen(
        "\"name\": \"factory\",",
        "\"name\": \"factory\" \"oops\",",
        1,
    ));
    assert_eq!(d.line, 3, "{d}");
    let text = good.replacen("\"type\": \"Point\"", "\"type\": \"Polygon\"", 1);
    let d = refuse_first(&text);
    assert!(d.message.contains("`Polygon` is neither a node"), "{d}");
    assert_eq!(d.line, line_col(&text, "\"Polygon\"", 0).0);

    // Two lanes in a corridor too narrow for two.
    let text = good.replacen("\"width\": 3.4,", "\"width\": 2.0,", 1);
    let d = refuse(&text);
    assert!(d.message.contains("two lanes need 2.60 m"), "{d}");

    // The service lane narrowed to one the forklift cannot turn into from the spurs: both
    // holding points where it meets them are refused, at their ids.
    let text = good.replacen(
        "\"width\": 2.6,\n          \"speed_limit\": 0.8,\n          \"two_way\": false,",
        "\"width\": 1.6,\n          \"speed_limit\": 0.8,\n          \"two_way\": false,",
        1,
    );
    assert_ne!(text, good, "the fixture did not apply");
    let e = RoadMap::from_source(&Source::new("bad.geojson", text.as_str())).unwrap_err();
    assert_eq!(e.0.len(), 2, "{e}");
    assert!(
        e.0[0].message.starts_with("node 8: corridors turn here"),
        "{e}"
    );
    assert!(
        e.0[0].message.contains("needs a corridor 2.38 m wide"),
        "{e}"
    );
    assert!(
        e.0[1].message.starts_with("node 10: corridors turn here"),
        "{e}"
    );
    assert_eq!(e.0[0].line, line_col(&text, "\"id\": 8,", 0).0);

    // A file that cannot be read.
    let e = RoadMap::load("no/such/map.geojson").unwrap_err();
    assert!(
        e.to_string().contains("no/such/map.geojson: cannot read"),
        "{e}"
    );
}

#[test]
fn a_nav2_graph_with_lines_left_out_loads() {
    // Nav2 writes edges as MultiLineStrings without coordinates, one feature per direction.
    let text = r#"{
  "type": "FeatureCollection",
  "features": [
    {"type": "Feature", "geometry": {"type": "Point", "coordinates": [0.0, 0.0]}, "properties": {"id": 0, "frame": "map"}},
    {"type": "Feature", "geometry": {"type": "Point", "coordinates": [3.0, 4.0]}, "properties": {"id": 1, "frame": "map"}},
    {"type": "Feature", "geometry": {"type": "MultiLineString"}, "properties": {"id": 2, "startid": 0, "endid": 1, "cost": 2.5, "overridable": false, "metadata": {"width": 2.0, "speed_limit": 0.5, "aisle_number": 14}}},
    {"type": "Feature", "geometry": {"type": "MultiLineString"}, "properties": {"id": 3, "startid": 1, "endid": 0, "metadata": {"width": 2.0}}}
  ]
}"#;
    let m =
        RoadMap::from_source(&Source::new("nav2.geojson", text)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.edges.len(), 2);
    assert_eq!(m.edges[0].twin, Some(1));
    assert!((m.edges[0].length_m - 5.0).abs() < 1e-12);
    // 5 m at 0.5 m/s plus Nav2's cost of 2.5 s.
    assert!((m.edges[0].cost_s() - 12.5).abs() < 1e-12);
    assert_eq!(m.edges[0].lanes, 1);
}
