//! (1) Two robots entering one single-lane corridor from opposite ends: the second waits at a
//! holding point, exactly as long as a hand computation says, and nobody meets head-on.

mod common;

use common::{Builder, drives, edge};
use fleet::{FleetManager, Safety, Stop, Trajectory, check};

/// S1 ─ J1 ═══ J2 ─ G1 (═ single lane, 10 m), S2 ─ W2 ─ J2 (W2 a holding point), J1 ─ G2;
/// every edge 4 m except the corridor, all at 1 m/s.
fn layout() -> (roadmap::RoadMap, [usize; 7]) {
    let mut b = Builder::default();
    let s1 = b.node(0.0, 0.0, false);
    let j1 = b.node(4.0, 0.0, false);
    let j2 = b.node(14.0, 0.0, false);
    let g1 = b.node(18.0, 0.0, false);
    let w2 = b.node(14.0, -4.0, true);
    let s2 = b.node(14.0, -8.0, false);
    let g2 = b.node(4.0, -4.0, false);
    b.corridor(s1, j1, 2, 1.0, true);
    b.corridor(j1, j2, 1, 1.0, true);
    b.corridor(j2, g1, 2, 1.0, true);
    b.corridor(s2, w2, 2, 1.0, true);
    b.corridor(w2, j2, 2, 1.0, true);
    b.corridor(j1, g2, 2, 1.0, true);
    (b.build(), [s1, j1, j2, g1, w2, s2, g2])
}

#[test]
fn second_robot_waits_at_the_holding_point() {
    let (map, [s1, j1, j2, g1, w2, s2, g2]) = layout();
    let safety = Safety::default();
    let m = safety.margin_s;
    let mut fm = FleetManager::new(&map, safety, &[s1, s2]).expect("distinct starts");
    let a = fm
        .request(
            0,
            0.0,
            &[Stop {
                node: g1,
                dwell_s: 0.0,
            }],
        )
        .expect("first robot granted");
    let b = fm
        .request(
            1,
            0.0,
            &[Stop {
                node: g2,
                dwell_s: 0.0,
            }],
        )
        .expect("second robot granted");
    assert_eq!(a.nodes, vec![s1, j1, j2, g1]);
    assert_eq!(b.nodes, vec![s2, w2, j2, j1, g2]);
    // The first one drives through: 4 + 10 + 4 s.
    assert!((a.finish_s - 18.0).abs() < 1e-6, "{}", a.finish_s);
    assert!(a.wait_s() < 1e-6);
    // By hand (node radius r = 2 m, margin m, 1 m/s): robot 0 holds J2 over
    // [14 - r - m, 14 + r + m]; robot 1, leaving W2 at d, reaches J2 at d + 4 and wants it
    // from d + 4 - r - m, so d >= 14 + 2m. (The corridor alone would need d >= 10 + 2m: it
    // enters at d + 4 once robot 0, in it over [4 - m, 14 + m], has left.)
    let d = 14.0 + 2.0 * m;
    assert_eq!(b.segments.len(), 2, "start → W2, W2 → G2");
    assert_eq!(b.segments[0].end_node, w2);
    assert!(b.segments[0].wait_s < 1e-6, "leaves its start at once");
    assert!(
        (b.segments[1].depart_s - d).abs() < 1e-6,
        "{}",
        b.segments[1].depart_s
    );
    assert!(
        (b.segments[1].wait_s - (d - 4.0)).abs() < 1e-6,
        "waits 10.1 s at W2"
    );
    assert!((b.wait_s() - (d - 4.0)).abs() < 1e-6);
    assert!((b.finish_s - (d + 18.0)).abs() < 1e-6, "{}", b.finish_s);
    // Both arrive, and the checker finds nothing.
    assert_eq!(a.goal(), g1);
    assert_eq!(b.goal(), g2);
    let trajs = [
        Trajectory {
            start: s1,
            drives: drives(&a),
        },
        Trajectory {
            start: s2,
            drives: drives(&b),
        },
    ];
    let c = check(&map, &safety, &trajs, 100.0);
    assert_eq!(c.total(), 0, "{c:?}");
    // Without the wait at W2 they would have met head-on in the corridor.
    let mut hurried = trajs.clone();
    let wait = b.segments[1].wait_s;
    for dr in hurried[1].drives.iter_mut().skip(1) {
        dr.enter_s -= wait;
        dr.exit_s -= wait;
    }
    let c = check(&map, &safety, &hurried, 100.0);
    assert!(c.head_on >= 1, "{c:?}");
    // The corridor is one resource for both directions: the other way round too.
    let e = edge(&map, j2, j1);
    assert!(b.passes.iter().any(|p| p.edge == e));
}

#[test]
fn refuses_a_goal_another_robot_is_parked_on() {
    let (map, [s1, _, _, _, _, s2, _]) = layout();
    let mut fm = FleetManager::new(&map, Safety::default(), &[s1, s2]).expect("starts");
    let r = fm.request(
        0,
        0.0,
        &[Stop {
            node: s2,
            dwell_s: 0.0,
        }],
    );
    assert_eq!(r, Err(fleet::FleetError::GoalHeld { node: s2, by: 1 }));
    assert_eq!(fm.reservations(), 0, "nothing reserved on a refusal");
}
