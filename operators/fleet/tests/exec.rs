//! `Exec` against robots that are late at random: on generated factory grids, forklifts that
//! crawl, stop for a while and go on, each only as far as its limit. Checked every step from the
//! positions alone (knowing nothing of the queues): never two in one intersection, never two
//! head-on in one corridor, never a follower closer than the gap; and nobody waits for ever.

use fleet::{Exec, FleetManager, Safety, Stop};
use roadmap::generate::{SplitMix, factory_grid};
use roadmap::{NodeIx, RoadMap};

struct Bot {
    /// The path (nodes, arc length at each) of the grant being driven.
    path: Option<(Vec<NodeIx>, Vec<f64>, Vec<usize>)>,
    along: f64,
    node: NodeIx,
    speed: f64,
    paused: u32,
    retry_at: f64,
}

/// Where a robot is: the nodes whose circle it is inside, and the corridor (resource key,
/// directed edge, distance into it) it is inside, if any.
fn occupancy(map: &RoadMap, b: &Bot, radius: f64) -> (Vec<NodeIx>, Option<(usize, usize, f64)>) {
    let Some((nodes, arcs, edges)) = &b.path else {
        return (vec![b.node], None);
    };
    let mut at: Vec<NodeIx> = nodes
        .iter()
        .zip(arcs)
        .filter(|(_, a)| (b.along - **a).abs() < radius - 1e-9)
        .map(|(n, _)| *n)
        .collect();
    at.dedup();
    let mut inside = None;
    for (i, &e) in edges.iter().enumerate() {
        if b.along > arcs[i] + 1e-9 && b.along < arcs[i + 1] - 1e-9 {
            let edge = &map.edges[e];
            let key = edge.twin.map_or(e, |t| t.min(e));
            inside = Some((key, e, b.along - arcs[i]));
        }
    }
    (at, inside)
}

/// Runs `robots` late robots on a grid of `seed` for 3000 s; `obey`: each drives only to its
/// limit (else to the end of its path, as if there were no fleet manager). The first meeting or
/// standstill found, in words; else the trips done.
fn run(seed: u64, robots: usize, obey: bool) -> Result<usize, String> {
    let map = factory_grid(if robots > 8 { 64 } else { 36 }, seed);
    let safety = Safety {
        node_radius_m: 2.6,
        lanes_apart: false,
        ..Safety::default()
    };
    let holding: Vec<NodeIx> = (0..map.nodes.len())
        .filter(|&n| map.nodes[n].holding)
        .collect();
    if holding.len() <= robots + 2 {
        return Err(format!("seed {seed}: too few holding points"));
    }
    let mut rng = SplitMix(seed);
    let starts: Vec<NodeIx> = holding.iter().copied().take(robots).collect();
    let mut fm = FleetManager::new(&map, safety, &starts).expect("starts");
    let mut ex = Exec::new(&map, safety, robots);
    let mut bots: Vec<Bot> = starts
        .iter()
        .map(|&n| Bot {
            path: None,
            along: 0.0,
            node: n,
            speed: 0.3 + 0.7 * rng.unit(),
            paused: 0,
            retry_at: 0.0,
        })
        .collect();
    let dt = 0.1;
    let mut done = 0;
    let mut still = 0;
    for step in 0..30_000 {
        let now = step as f64 * dt;
        let mut moved = false;
        for (r, b) in bots.iter_mut().enumerate() {
            if b.path.is_none() && now >= b.retry_at {
                let goal = holding[rng.below(holding.len())];
                let ok = goal != b.node && fm.parked_on(goal).is_none();
                let grant = ok
                    .then(|| {
                        fm.request(
                            r,
                            now,
                            &[Stop {
                                node: goal,
                                dwell_s: 0.0,
                            }],
                        )
                        .ok()
                    })
                    .flatten();
                match grant {
                    Some(g) if !g.passes.is_empty() => {
                        ex.start(&map, &g);
                        let edges: Vec<usize> = g.passes.iter().map(|p| p.edge).collect();
                        let mut arcs = vec![0.0];
                        for &e in &edges {
                            arcs.push(arcs[arcs.len() - 1] + map.edges[e].length_m);
                        }
                        b.path = Some((g.nodes.clone(), arcs, edges));
                        b.along = 0.0;
                    }
                    _ => b.retry_at = now + 1.0,
                }
            }
            let Some((nodes, arcs, _)) = &b.path else {
                continue;
            };
            let total = arcs[arcs.len() - 1];
            let end = nodes[nodes.len() - 1];
            let limit = match ex.limit_m(r) {
                Some(l) if obey => l,
                _ => total,
            };
            if b.paused > 0 {
                b.paused -= 1;
            } else if rng.unit() < 0.002 {
                b.paused = 100 + rng.below(500) as u32;
            } else {
                let next = (b.along + b.speed * dt).min(limit).max(b.along);
                moved |= next > b.along + 1e-9;
                b.along = next;
            }
            ex.progress(r, b.along);
            for (robot, res) in ex.taken() {
                fm.pin(robot, res, now);
            }
            if b.along >= total - 1e-9 {
                b.node = end;
                b.path = None;
                done += 1;
            }
        }
        // The positions alone.
        let occ: Vec<_> = bots
            .iter()
            .map(|b| occupancy(&map, b, safety.node_radius_m))
            .collect();
        for i in 0..robots {
            for j in i + 1..robots {
                let (ni, ci) = &occ[i];
                let (nj, cj) = &occ[j];
                if let Some(n) = ni.iter().find(|n| nj.contains(n)) {
                    return Err(format!(
                        "seed {seed}, t {now:.1}: robots {i} and {j} both at node {n}"
                    ));
                }
                if let (Some((ki, ei, di)), Some((kj, ej, dj))) = (ci, cj)
                    && ki == kj
                {
                    if ei != ej {
                        return Err(format!(
                            "seed {seed}, t {now:.1}: robots {i} and {j} head-on in corridor {ki}"
                        ));
                    }
                    if (di - dj).abs() < safety.gap_m - 1e-6 {
                        return Err(format!(
                            "seed {seed}, t {now:.1}: robots {i} and {j} {:.2} m apart in corridor {ki}",
                            (di - dj).abs()
                        ));
                    }
                }
            }
        }
        // A cycle of robots each standing at its limit waiting for the next: a deadlock.
        let stuck: Vec<bool> = (0..robots)
            .map(|r| {
                bots[r].path.is_some()
                    && bots[r].paused == 0
                    && ex.limit_m(r).is_some_and(|l| l <= bots[r].along + 1e-9)
            })
            .collect();
        for r in 0..robots {
            let mut chain = vec![r];
            let mut at = r;
            while stuck[at]
                && let Some(next) = ex.waiting_for(at)
            {
                if chain.contains(&next) {
                    let show: Vec<String> = chain
                        .iter()
                        .map(|&c| {
                            let (n, a, _) = bots[c].path.as_ref().expect("busy");
                            format!(
                                "robot {c} at {:.2} of {:?} / {:?}, limit {:?}",
                                bots[c].along,
                                n,
                                a,
                                ex.limit_m(c)
                            )
                        })
                        .collect();
                    return Err(format!(
                        "seed {seed}, t {now:.1}: deadlock: {chain:?} then {next}: {}",
                        show.join("; ")
                    ));
                }
                chain.push(next);
                at = next;
            }
        }
        let busy = bots.iter().any(|b| b.path.is_some());
        let resting = bots.iter().any(|b| b.paused > 0);
        still = if moved || !busy || resting {
            0
        } else {
            still + 1
        };
        if still >= 600 {
            return Err(format!(
                "seed {seed}, t {now:.1}: nobody can move for 60 s: waits {:?}",
                (0..robots).map(|r| ex.waiting_for(r)).collect::<Vec<_>>()
            ));
        }
    }
    Ok(done)
}

const ROBOTS: usize = 8;

#[test]
fn late_robots_never_meet_and_never_wait_for_ever() {
    for seed in 1..=12 {
        let trips = run(seed, ROBOTS, true).unwrap_or_else(|e| panic!("{e}"));
        eprintln!("seed {seed}: {trips} trips");
        // Five robots, 3000 s, trips of a few tens of metres at 0.3–1 m/s with pauses.
        assert!(trips >= 30, "seed {seed}: only {trips} trips");
    }
}

/// The same robots ignoring their limits do meet: the check above can fail.
#[test]
fn robots_that_ignore_their_limits_meet() {
    let met = (1..=12)
        .filter(|&seed| run(seed, ROBOTS, false).is_err())
        .count();
    assert!(met >= 10, "only {met} of 12 runs met");
}
