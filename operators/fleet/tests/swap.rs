//! (2) A deadlock-prone layout: two forklifts swapping the ends of a single-lane corridor,
//! again and again. Lock-step "enter when the next edge is free" would let both in and leave
//! them nose to nose; the reservations make one wait, and every swap completes.

mod common;

use common::{Builder, drives};
use fleet::{FleetError, FleetManager, Safety, Stop, Trajectory, check};

/// HP1, HP2 ─ P ═══ Q ─ HQ1, HQ2: the corridor P–Q single-lane, 10 m; the sidings 4 m,
/// holding points; all 1 m/s.
fn layout() -> (roadmap::RoadMap, [usize; 6]) {
    let mut b = Builder::default();
    let p = b.node(0.0, 0.0, false);
    let q = b.node(10.0, 0.0, false);
    let hp1 = b.node(-4.0, 0.0, true);
    let hp2 = b.node(0.0, 4.0, true);
    let hq1 = b.node(14.0, 0.0, true);
    let hq2 = b.node(10.0, 4.0, true);
    b.corridor(p, q, 1, 1.0, true);
    for (a, c) in [(hp1, p), (hp2, p), (hq1, q), (hq2, q)] {
        b.corridor(a, c, 2, 1.0, true);
    }
    (b.build(), [p, q, hp1, hp2, hq1, hq2])
}

#[test]
fn swapping_ends_completes_without_conflict() {
    let (map, [_, _, hp1, hp2, hq1, hq2]) = layout();
    let safety = Safety::default();
    let m = safety.margin_s;
    let mut fm = FleetManager::new(&map, safety, &[hp1, hq1]).expect("starts");
    // Robot 0 goes HP1 → HQ2 → HP1 → …, robot 1 HQ1 → HP2 → HQ1 → …: each time both cross.
    let goals = [[hq2, hp1], [hp2, hq1]];
    let rounds = 6;
    let mut done = [0usize; 2];
    let mut trajs = [
        Trajectory {
            start: hp1,
            drives: Vec::new(),
        },
        Trajectory {
            start: hq1,
            drives: Vec::new(),
        },
    ];
    let mut first = Vec::new();
    while done.iter().any(|&d| d < rounds) {
        // The next free robot asks (time order; robot 0 first on a tie).
        let r = (0..2)
            .filter(|&r| done[r] < rounds)
            .min_by(|&a, &b| {
                let fa = fm.free_at(a).unwrap_or(f64::INFINITY);
                let fb = fm.free_at(b).unwrap_or(f64::INFINITY);
                fa.total_cmp(&fb)
            })
            .expect("a robot is left");
        let now = fm.free_at(r).expect("robot exists");
        let goal = goals[r][done[r] % 2];
        let g = fm
            .request(
                r,
                now,
                &[Stop {
                    node: goal,
                    dwell_s: 5.0,
                }],
            )
            .expect("each swap is granted");
        assert_eq!(g.goal(), goal);
        assert!(g.finish_s.is_finite() && g.finish_s < now + 200.0);
        if first.len() < 2 {
            first.push(g.clone());
        }
        trajs[r].drives.extend(drives(&g));
        done[r] += 1;
    }
    // By hand, the first crossing: robot 0 runs HP1 → P → Q → HQ2 over [0, 18] and holds Q
    // over [12 - m, 16 + m]; robot 1 leaving HQ1 at d reaches Q at d + 4, so d >= 14 + 2m, and
    // arrives at HP2 at d + 18; then dwells 5 s.
    assert!(
        (first[0].finish_s - 23.0).abs() < 1e-6,
        "{}",
        first[0].finish_s
    );
    let d = 14.0 + 2.0 * m;
    assert!(
        (first[1].finish_s - (d + 18.0 + 5.0)).abs() < 1e-6,
        "{}",
        first[1].finish_s
    );
    let end = fm
        .free_at(0)
        .unwrap_or(0.0)
        .max(fm.free_at(1).unwrap_or(0.0));
    let c = check(&map, &safety, &trajs, end + 10.0);
    assert_eq!(c.total(), 0, "{c:?}");
    // Every corridor crossing happened: each robot drove P–Q or Q–P once per round.
    for t in &trajs {
        let crossings = t
            .drives
            .iter()
            .filter(|d| map.edges[d.edge].lanes == 1)
            .count();
        assert_eq!(crossings, rounds);
    }
}

#[test]
fn a_direct_swap_into_each_others_place_is_refused_not_granted() {
    // With no siding free, swapping two parked robots cannot be scheduled: say so.
    let (map, [_, _, hp1, _, hq1, _]) = layout();
    let mut fm = FleetManager::new(&map, Safety::default(), &[hp1, hq1]).expect("starts");
    let a = fm.request(
        0,
        0.0,
        &[Stop {
            node: hq1,
            dwell_s: 0.0,
        }],
    );
    let b = fm.request(
        1,
        0.0,
        &[Stop {
            node: hp1,
            dwell_s: 0.0,
        }],
    );
    assert!(
        matches!(a, Err(FleetError::GoalHeld { by: 1, .. })),
        "{a:?}"
    );
    assert!(
        matches!(b, Err(FleetError::GoalHeld { by: 0, .. })),
        "{b:?}"
    );
}
