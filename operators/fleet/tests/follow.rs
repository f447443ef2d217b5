//! Followers in one direction of a corridor keep the safe gap: a hand-computed wait.

mod common;

use common::{Builder, drives};
use fleet::{FleetManager, Safety, Stop, Trajectory, check};

#[test]
fn follower_waits_until_it_is_a_gap_behind() {
    // A' ─2 m─ A ───20 m─── B ─4 m─ C, two lanes, 1 m/s. Robot 0 at A drives to C, robot 1
    // at A' to B, right behind it.
    let mut b = Builder::default();
    let a2 = b.node(-2.0, 0.0, false);
    let a = b.node(0.0, 0.0, false);
    let bb = b.node(20.0, 0.0, false);
    let c = b.node(24.0, 0.0, false);
    b.corridor(a2, a, 2, 1.0, true);
    b.corridor(a, bb, 2, 1.0, true);
    b.corridor(bb, c, 2, 1.0, true);
    let map = b.build();
    // A small node radius, so that the gap is what binds.
    let safety = Safety {
        node_radius_m: 0.5,
        gap_m: 4.0,
        margin_s: 0.05,
        lanes_apart: true,
    };
    let mut fm = FleetManager::new(&map, safety, &[a, a2]).expect("starts");
    let lead = fm
        .request(
            0,
            0.0,
            &[Stop {
                node: c,
                dwell_s: 0.0,
            }],
        )
        .expect("granted");
    let follow = fm
        .request(
            1,
            0.0,
            &[Stop {
                node: bb,
                dwell_s: 0.0,
            }],
        )
        .expect("granted");
    // By hand: robot 0 is on A → B over [0, 20]; robot 1, leaving A' at d, enters A → B at
    // d + 2 and must be 4 m / 1 m/s = 4 s behind: d + 2 >= 4, so d = 2 (the node A, held by
    // robot 0 until 0.5 + m, binds less: d + 2 - 0.5 - m >= 0.5 + m).
    assert!(
        (follow.passes[0].enter_s - 2.0).abs() < 1e-6,
        "{:?}",
        follow.passes
    );
    assert!((follow.passes[1].enter_s - lead.passes[0].enter_s - 4.0).abs() < 1e-6);
    assert!((follow.wait_s() - 2.0).abs() < 1e-6);
    let trajs = [
        Trajectory {
            start: a,
            drives: drives(&lead),
        },
        Trajectory {
            start: a2,
            drives: drives(&follow),
        },
    ];
    let c0 = check(&map, &safety, &trajs, 60.0);
    assert_eq!(c0.total(), 0, "{c0:?}");
    // Without the wait it would have been 2 m behind.
    let mut hurried = trajs.clone();
    for d in &mut hurried[1].drives {
        d.enter_s -= 2.0;
        d.exit_s -= 2.0;
    }
    let c1 = check(&map, &safety, &hurried, 60.0);
    assert_eq!(c1.follow, 1, "{c1:?}");
}
