//! (3) The conflict checker itself: synthetic trajectories with a head-on meeting, a
//! too-close follower, a shared node and a broken trajectory are caught; safe ones are not.

mod common;

use common::{Builder, edge};
use fleet::{Drive, Safety, Trajectory, check};

/// P ═══ Q ─── R ─── T: P–Q single-lane, the others two-lane, all 10 m at 1 m/s.
fn layout() -> (roadmap::RoadMap, [usize; 4]) {
    let mut b = Builder::default();
    let p = b.node(0.0, 0.0, false);
    let q = b.node(10.0, 0.0, false);
    let r = b.node(20.0, 0.0, false);
    let t = b.node(30.0, 0.0, false);
    b.corridor(p, q, 1, 1.0, true);
    b.corridor(q, r, 2, 1.0, true);
    b.corridor(r, t, 2, 1.0, true);
    (b.build(), [p, q, r, t])
}

fn drive(edge: usize, enter_s: f64, exit_s: f64) -> Drive {
    Drive {
        edge,
        enter_s,
        exit_s,
    }
}

#[test]
fn catches_a_head_on_meeting_in_a_single_lane_corridor() {
    let (map, [p, q, _, _]) = layout();
    let s = Safety::default();
    let pq = edge(&map, p, q);
    let qp = edge(&map, q, p);
    let trajs = [
        Trajectory {
            start: p,
            drives: vec![drive(pq, 0.0, 10.0)],
        },
        Trajectory {
            start: q,
            drives: vec![drive(qp, 5.0, 15.0)],
        },
    ];
    let c = check(&map, &s, &trajs, 30.0);
    assert_eq!(c.head_on, 1, "{c:?}");
    assert_eq!(c.node, 0, "{c:?}");
    // One after the other (robot 1 coming from T, passing robot 0 in the two-lane Q–R, then
    // taking the corridor after robot 0 has left it) is fine.
    let (r, t) = (2, 3);
    let safe = [
        Trajectory {
            start: p,
            drives: vec![
                drive(pq, 0.0, 10.0),
                drive(edge(&map, q, r), 10.0, 20.0),
                drive(edge(&map, r, t), 20.0, 30.0),
            ],
        },
        Trajectory {
            start: r,
            drives: vec![drive(edge(&map, r, q), 15.0, 25.0), drive(qp, 25.0, 35.0)],
        },
    ];
    let c = check(&map, &s, &safe, 50.0);
    assert_eq!(c.total(), 0, "{c:?}");
    // Robot 1 entering the corridor at 8 s, while robot 0 is in it until 10 s: head-on.
    let mut early = safe.clone();
    early[1].drives = vec![drive(edge(&map, r, q), -2.0, 8.0), drive(qp, 8.0, 18.0)];
    let c = check(&map, &s, &early, 50.0);
    assert_eq!(c.head_on, 1, "{c:?}");
}

#[test]
fn two_lanes_may_carry_both_directions() {
    let (map, [_, q, r, _]) = layout();
    let s = Safety::default();
    let trajs = [
        Trajectory {
            start: q,
            drives: vec![drive(edge(&map, q, r), 0.0, 10.0)],
        },
        Trajectory {
            start: r,
            drives: vec![drive(edge(&map, r, q), 0.0, 10.0)],
        },
    ];
    // They pass each other; but each ends on the node the other left at time 0: fine.
    let c = check(&map, &s, &trajs, 30.0);
    assert_eq!(c.total(), 0, "{c:?}");
}

#[test]
fn catches_a_follower_closer_than_the_gap() {
    let (map, [p, q, r, t]) = layout();
    // A small node radius, so that only the gap is at stake.
    let s = Safety {
        node_radius_m: 0.5,
        gap_m: 4.0,
        margin_s: 0.0,
        lanes_apart: true,
    };
    let (pq, qr) = (edge(&map, p, q), edge(&map, q, r));
    let follower = |behind: f64| {
        [
            Trajectory {
                start: q,
                drives: vec![drive(qr, 10.0, 20.0), drive(edge(&map, r, t), 20.0, 30.0)],
            },
            Trajectory {
                start: p,
                drives: vec![
                    drive(pq, behind, 10.0 + behind),
                    drive(qr, 10.0 + behind, 20.0 + behind),
                ],
            },
        ]
    };
    // 2 s behind at 1 m/s: 2 m < 4 m.
    let c = check(&map, &s, &follower(2.0), 40.0);
    assert_eq!(c.follow, 1, "{c:?}");
    assert_eq!(c.head_on + c.node, 0, "{c:?}");
    // 5 s behind: 5 m, fine.
    let c = check(&map, &s, &follower(5.0), 40.0);
    assert_eq!(c.total(), 0, "{c:?}");
}

#[test]
fn catches_two_robots_on_one_node() {
    let (map, [p, q, _, _]) = layout();
    let s = Safety::default();
    let trajs = [
        Trajectory {
            start: q,
            drives: vec![],
        },
        Trajectory {
            start: p,
            drives: vec![drive(edge(&map, p, q), 0.0, 10.0)],
        },
    ];
    let c = check(&map, &s, &trajs, 30.0);
    assert_eq!(c.node, 1, "{c:?}");
}

#[test]
fn catches_broken_trajectories() {
    let (map, [p, q, r, _]) = layout();
    let s = Safety::default();
    let qr = edge(&map, q, r);
    // Starts at P but drives Q → R; and a drive at 2 m/s on a 1 m/s corridor.
    let trajs = [
        Trajectory {
            start: p,
            drives: vec![drive(qr, 0.0, 10.0)],
        },
        Trajectory {
            start: r,
            drives: vec![drive(edge(&map, r, q), 100.0, 105.0)],
        },
    ];
    let c = check(&map, &s, &trajs, 200.0);
    assert_eq!(c.broken, 2, "{c:?}");
}
