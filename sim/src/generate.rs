//! Seeded random scenarios: straight corridors with boxes a forklift fits past, for measuring
//! the stack over many cases rather than the few shipped ones.
//!
//! [`corridor`]`(seed)`: a corridor 20–30 m long and 2.6–3.5 m wide with walls, one to three
//! boxes (0.4–0.9 m a side), each leaving a free gap of at least 1.3 m on one side (the 0.80 m
//! forklift with 0.25 m a side), boxes on opposite sides at least 4 m apart along the corridor,
//! a cruise speed of 0.6–1.0 m/s and lidar range noise of 0.02 m. The same seed gives the same
//! scenario, on any machine.
//!
//! [`Family`]: what `forkflow sim --random N --seed S --min-gap M` runs — cases drawn from a
//! family's seed and their own index: straight, bending (15–40°) and L-shaped corridors, a
//! quarter of them loaded, one to three boxes each leaving a gap from the minimum (1.2 m, 1.3 m
//! loaded: the truck's width and 0.20 m a side) to 0.8 m more, on straight ones sometimes a box
//! that drives in and parks beside the way, and one case in ten closed (a gap
//! narrower than the truck: `expect: failure`). [`Case`] says what each was drawn to test.

use config::Source;

use crate::Scenario;

/// SplitMix64: small, seeded, the same everywhere.
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The free gap a box leaves beside it at least, m.
pub const MIN_GAP_M: f64 = 1.3;

/// The scenario of `seed` as scenario-file text (what [`corridor`] parses).
pub fn corridor_yaml(seed: u64) -> String {
    let mut r = Rng(seed);
    let length = r.uniform(20.0, 30.0);
    let width = r.uniform(2.6, 3.5);
    let speed = r.uniform(0.6, 1.0);
    let n = 1 + (r.next() % 3) as usize;
    let half = width / 2.0;
    // Boxes between 5 m from the start and 4 m before the goal, in order along the corridor.
    let mut boxes: Vec<(f64, f64, f64, f64)> = Vec::new();
    let mut attempts = 0;
    while boxes.len() < n && attempts < 200 {
        attempts += 1;
        let (sx, sy) = (r.uniform(0.4, 0.9), r.uniform(0.4, 0.9));
        let x = r.uniform(5.0, length - 4.0);
        let left = r.next().is_multiple_of(2);
        // Against its wall, pushed out by up to what still leaves the gap on the other side.
        let room = width - sy - MIN_GAP_M;
        if room < 0.0 {
            continue;
        }
        let off = r.uniform(0.0, room.min(0.6));
        let y = if left {
            half - off - sy / 2.0
        } else {
            -half + off + sy / 2.0
        };
        let clash = boxes.iter().any(|&(bx, by, bsx, _)| {
            let along = (bx - x).abs();
            if (by > 0.0) != left {
                along < 4.0
            } else {
                along < (bsx + sx) / 2.0 + 0.5
            }
        });
        if !clash {
            boxes.push((x, y, sx, sy));
        }
    }
    boxes.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut s = format!(
        "name: corridor_{seed}\n\
         corridor: {{ points: [[0, 0], [{length:.3}, 0]], width: {width:.3} }}\n\
         walls: true\n\
         start: [0.5, 0.0, 0.0]\n\
         goal: [{:.3}, 0.0]\n\
         speed: {speed:.3}\n\
         lidar: {{ noise_std: 0.02, seed: {} }}\n\
         obstacles:\n",
        length - 1.0,
        seed % 1000 + 1
    );
    for (x, y, sx, sy) in &boxes {
        s += &format!("  - box: [{x:.3}, {y:.3}, {sx:.3}, {sy:.3}]\n");
    }
    s += &format!(
        "time_limit_s: {:.0}\n",
        (length / speed * 3.0).ceil() + 20.0
    );
    s
}

/// The scenario of `seed` (see the module's documentation).
pub fn corridor(seed: u64) -> Scenario {
    parse_generated(&format!("corridor_{seed}"), &corridor_yaml(seed))
}

/// The narrowest gap a feasible case of a [`Family`] leaves the unloaded truck, m: its width
/// (0.80 m) and the side clearance the road maps demand of corridors (0.20 m) each side: 1.2 m.
pub const FEASIBLE_GAP_M: f64 =
    forklift::Footprint::UNLOADED.width_m + 2.0 * roadmap::map::SIDE_CLEARANCE_M;

/// The same for the loaded truck (0.90 m wide with its bin): 1.3 m.
pub const FEASIBLE_GAP_LOADED_M: f64 =
    forklift::Footprint::LOADED.width_m + 2.0 * roadmap::map::SIDE_CLEARANCE_M;

/// The shape of a generated corridor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// One straight segment.
    Straight,
    /// Two segments with a bend of 15–40° between them.
    Bend,
    /// Two segments at a right angle.
    L,
}

/// A family of generated corridors (`forkflow sim --random N --seed S --min-gap M`): every case
/// is drawn from the family's seed and its own index, so case `k` is the same whatever `N`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Family {
    /// The family's seed.
    pub seed: u64,
    /// The narrowest gap a feasible case leaves beside a box, m: at least [`FEASIBLE_GAP_M`]
    /// (a loaded case at least [`FEASIBLE_GAP_LOADED_M`]).
    pub min_gap_m: f64,
}

impl Default for Family {
    fn default() -> Self {
        Self {
            seed: 1,
            min_gap_m: FEASIBLE_GAP_M,
        }
    }
}

/// Why a family cannot be generated.
#[derive(Debug, Clone, PartialEq)]
pub enum FamilyError {
    /// The minimum gap is not a number from [`FEASIBLE_GAP_M`] to [`MAX_MIN_GAP_M`].
    MinGap(f64),
}

impl std::fmt::Display for FamilyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FamilyError::MinGap(g) => write!(
                f,
                "--min-gap must be a number of metres from {FEASIBLE_GAP_M:.1} (the unloaded truck's width and 0.20 m a side) to {MAX_MIN_GAP_M:.1}, got {g}"
            ),
        }
    }
}

impl std::error::Error for FamilyError {}

/// The widest minimum gap a family takes, m (a corridor of the family is at least 2.6 m wide, a
/// box at least 0.4 m).
pub const MAX_MIN_GAP_M: f64 = 2.0;

/// One generated case: its scenario as a file's text, and what it was drawn to test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Case {
    /// Its name (`random_<seed>_<index>`), also the scenario's.
    pub name: String,
    /// The scenario file's text.
    #[serde(skip)]
    pub yaml: String,
    /// The narrowest free gap beside a box (static or parked), m.
    pub narrowest_gap_m: f64,
    /// Too narrow to pass anywhere (narrower than the truck): the case expects a safe stop.
    pub closed: bool,
    /// The truck carries a bin (wider, slower).
    pub loaded: bool,
    /// The corridor's shape.
    pub shape: Shape,
    /// A box drives in while the truck approaches and parks beside the way.
    pub moving_box: bool,
}

impl Family {
    /// The family, checked.
    pub fn new(seed: u64, min_gap_m: f64) -> Result<Self, FamilyError> {
        // 0.80 + 2 × 0.20 is 1.2000000000000002 in floating point: 1.2 as typed is taken.
        if !(min_gap_m.is_finite() && (FEASIBLE_GAP_M - 1e-9..=MAX_MIN_GAP_M).contains(&min_gap_m))
        {
            return Err(FamilyError::MinGap(min_gap_m));
        }
        Ok(Self { seed, min_gap_m })
    }

    /// Case `index` of the family.
    pub fn case(&self, index: u64) -> Case {
        generate_case(self, index)
    }
}

impl Case {
    /// The case's scenario, parsed from its text.
    pub fn scenario(&self) -> Scenario {
        parse_generated(&self.name, &self.yaml)
    }
}

/// A generated scenario's text, parsed. The generator writes only what the format takes: a
/// refusal is a bug here, shown with the text.
fn parse_generated(name: &str, yaml: &str) -> Scenario {
    match Scenario::from_source(Source::new(format!("{name}.yml"), yaml.to_string())) {
        Ok(s) => s,
        Err(e) => panic!("generated scenario {name} refused: {e}\n{yaml}"),
    }
}

/// A box of a generated corridor: on segment `seg`, at `along` m from its start, centred
/// `lateral` m left of its centre line, `len` along and `wid` across, against the left wall or
/// the right one.
#[derive(Debug, Clone, Copy)]
struct GenBox {
    seg: usize,
    along: f64,
    lateral: f64,
    len: f64,
    wid: f64,
    left: bool,
}

fn generate_case(f: &Family, index: u64) -> Case {
    // Each case its own stream: the family's seed and the index, mixed.
    let mut r = Rng(f.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ index.wrapping_add(1));
    r.next();
    let name = format!("random_{}_{index}", f.seed);
    let shape = match r.next() % 10 {
        0..=5 => Shape::Straight,
        6 | 7 => Shape::Bend,
        _ => Shape::L,
    };
    let loaded = r.next().is_multiple_of(4);
    let closed = r.next().is_multiple_of(10);
    let width = r.uniform(2.6, 3.5);
    let speed = if loaded {
        r.uniform(0.5, 0.8)
    } else {
        r.uniform(0.6, 1.0)
    };
    let truck_w = forklift::Footprint::for_load(loaded).width_m;
    let min_gap = if loaded {
        f.min_gap_m.max(FEASIBLE_GAP_LOADED_M)
    } else {
        f.min_gap_m
    };
    // The centre line: segment lengths and the heading after the bend.
    let (lens, turn) = match shape {
        Shape::Straight => (vec![r.uniform(20.0, 30.0)], 0.0),
        Shape::Bend => {
            let sign = if r.next().is_multiple_of(2) {
                1.0
            } else {
                -1.0
            };
            (
                vec![r.uniform(10.0, 16.0), r.uniform(10.0, 16.0)],
                sign * r.uniform(15.0, 40.0).to_radians(),
            )
        }
        Shape::L => {
            let sign = if r.next().is_multiple_of(2) {
                1.0
            } else {
                -1.0
            };
            (
                vec![r.uniform(10.0, 16.0), r.uniform(10.0, 16.0)],
                sign * std::f64::consts::FRAC_PI_2,
            )
        }
    };
    let headings: Vec<f64> = (0..lens.len()).map(|i| i as f64 * turn).collect();
    let mut points = vec![(0.0f64, 0.0f64)];
    for (l, h) in lens.iter().zip(&headings) {
        let &(x, y) = points.last().unwrap_or(&(0.0, 0.0));
        points.push((x + l * h.cos(), y + l * h.sin()));
    }
    let half = width / 2.0;
    // Boxes: none within 5 m of the start, 4 m of the goal or 3 m of the bend.
    let n = 1 + (r.next() % 3) as usize;
    let mut boxes: Vec<(GenBox, f64)> = Vec::new();
    let total: f64 = lens.iter().sum();
    let mut attempts = 0;
    while boxes.len() < n && attempts < 400 {
        attempts += 1;
        let len = r.uniform(0.4, 0.9);
        let s = r.uniform(5.0, total - 4.0);
        let (seg, along) = if s < lens[0] {
            (0, s)
        } else {
            (1, s - lens[0])
        };
        if lens.len() > 1 && ((seg == 0 && lens[0] - along < 3.0) || (seg == 1 && along < 3.0)) {
            continue;
        }
        let left = r.next().is_multiple_of(2);
        // The gap it leaves on one side: the first box closes the way when the case is closed;
        // otherwise between the minimum and 0.8 m more. On its other side, between it and its
        // wall, it leaves less than the truck's width (never a second way through).
        let gap = if closed && boxes.is_empty() {
            r.uniform(0.3, truck_w - 0.1)
        } else {
            r.uniform(min_gap, (min_gap + 0.8).min(width - 0.4))
        };
        let mut off = r.uniform(0.0, 0.6);
        let mut wid = width - gap - off;
        if wid < 0.4 {
            wid = 0.4;
            off = width - gap - wid;
        }
        if off < 0.0 || off > truck_w - 0.1 {
            continue;
        }
        let lateral = if left {
            half - off - wid / 2.0
        } else {
            -half + off + wid / 2.0
        };
        let b = GenBox {
            seg,
            along,
            lateral,
            len,
            wid,
            left,
        };
        let clash = boxes.iter().any(|(o, _)| {
            let d = (arc(&lens, o) - arc(&lens, &b)).abs();
            if o.left != left {
                d < 4.0
            } else {
                d < (o.len + b.len) / 2.0 + 0.5
            }
        });
        if !clash {
            // The way past it is the wider of its two sides.
            boxes.push((b, gap.max(off)));
        }
    }
    boxes.sort_by(|a, b| arc(&lens, &a.0).total_cmp(&arc(&lens, &b.0)));
    let mut narrowest = boxes.iter().map(|(_, g)| *g).fold(width, f64::min);
    // A moving box, on straight open corridors only: down the lane from beyond the far end, it
    // parks against a wall leaving at least the minimum gap, and stays (driving off again along
    // the lane could run into a truck that has passed it).
    let mut moving = None;
    if shape == Shape::Straight && !closed && r.next().is_multiple_of(5) {
        let l = lens[0];
        let len = 0.8;
        let x = r.uniform(12.0_f64.min(l - 4.0), l - 4.0);
        let left = r.next().is_multiple_of(2);
        let gap = r.uniform(min_gap, (min_gap + 0.6).min(width - 0.4));
        let off = r.uniform(0.0, 0.6);
        let wid = width - gap - off;
        let y = if left {
            half - off - wid / 2.0
        } else {
            -half + off + wid / 2.0
        };
        // The way from its parking place to the far end is clear of the static boxes.
        let free = boxes
            .iter()
            .all(|(o, _)| arc(&lens, o) + o.len / 2.0 < x - len / 2.0 - 4.0);
        if free && wid >= 0.4 {
            // Parked while the truck is still 4 m short of it even at cruise from the start.
            let arrive = (0.8 * (x - len / 2.0 - 5.6) / speed).max(1.0);
            let away = l + 2.0;
            moving = Some(format!(
                "  - box: [{away:.3}, {y:.3}, {len:.3}, {wid:.3}]\n    moves: [[0, {away:.3}, {y:.3}], [{arrive:.3}, {x:.3}, {y:.3}]]\n"
            ));
            narrowest = narrowest.min(gap);
        }
    }
    let goal = {
        let &(x, y) = points.last().unwrap_or(&(0.0, 0.0));
        let h = *headings.last().unwrap_or(&0.0);
        (x - h.cos(), y - h.sin())
    };
    let pts: Vec<String> = points
        .iter()
        .map(|(x, y)| format!("[{x:.3}, {y:.3}]"))
        .collect();
    let mut s = format!(
        "# Generated: `forkflow sim --random` family seed {}, case {index}. {shape:?} corridor, \
         {}narrowest gap {narrowest:.3} m{}{}.\n\
         name: {name}\n\
         corridor: {{ points: [{}], width: {width:.3} }}\n\
         walls: true\n\
         start: [0.5, 0.0, 0.0]\n\
         goal: [{:.3}, {:.3}]\n\
         speed: {speed:.3}\n\
         lidar: {{ noise_std: 0.02, seed: {} }}\n",
        f.seed,
        if loaded { "loaded, " } else { "" },
        if closed { " (closed)" } else { "" },
        if moving.is_some() {
            ", a box that drives in and parks beside the way"
        } else {
            ""
        },
        pts.join(", "),
        goal.0,
        goal.1,
        index % 1000 + 1,
    );
    if loaded {
        s += "robot: { loaded: true }\n";
    }
    s += "obstacles:\n";
    for (b, _) in &boxes {
        let (cx, cy, yaw) = place(&points, &headings, b);
        s += &format!("  - box: [{cx:.3}, {cy:.3}, {:.3}, {:.3}]\n", b.len, b.wid);
        if yaw.abs() > 1e-9 {
            s += &format!("    yaw: {yaw:.6}\n");
        }
    }
    if let Some(m) = &moving {
        s += m;
    }
    s += &format!("time_limit_s: {:.0}\n", (total / speed * 3.0).ceil() + 30.0);
    if closed {
        s += "expect: failure\n";
    }
    Case {
        name,
        yaml: s,
        narrowest_gap_m: (narrowest * 1000.0).round() / 1000.0,
        closed,
        loaded,
        shape,
        moving_box: moving.is_some(),
    }
}

/// A box's distance along the whole centre line, m.
fn arc(lens: &[f64], b: &GenBox) -> f64 {
    lens[..b.seg].iter().sum::<f64>() + b.along
}

/// A box's centre and yaw on the map.
fn place(points: &[(f64, f64)], headings: &[f64], b: &GenBox) -> (f64, f64, f64) {
    let (x0, y0) = points[b.seg];
    let h = headings[b.seg];
    let (c, s) = (h.cos(), h.sin());
    (
        x0 + b.along * c - b.lateral * s,
        y0 + b.along * s + b.lateral * c,
        h,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_box_leaves_the_gap_and_the_same_seed_gives_the_same_corridor() {
        for seed in 0..300 {
            let s = corridor(seed);
            let w = s.corridor.width_m;
            assert!((2.6..3.5).contains(&w), "{seed}: {w}");
            assert!(!s.obstacles.is_empty() && s.obstacles.len() <= 3, "{seed}");
            for o in &s.obstacles {
                let c = o.centre_at(0.0);
                // The box's far side from its wall to the other wall.
                let free = w / 2.0 + c.y.abs() - o.size_y_m / 2.0;
                assert!(free >= MIN_GAP_M - 1e-3, "{seed}: gap {free}");
                assert!(
                    c.y.abs() + o.size_y_m / 2.0 <= w / 2.0 + 1e-9,
                    "{seed}: in the wall"
                );
            }
            assert_eq!(corridor_yaml(seed), corridor_yaml(seed));
        }
        assert_ne!(corridor_yaml(1), corridor_yaml(2));
    }

    /// The free gaps beside a box of a generated corridor, from the parsed scenario alone: the
    /// corridor segment its yaw follows, its centre's offset from that centre line, and the
    /// room between each of its long sides and the wall beyond it.
    fn gaps_beside(s: &Scenario, o: &crate::Obstacle, t_s: f64) -> (f64, f64) {
        let pts = &s.corridor.points;
        let half = s.corridor.width_m / 2.0;
        let c = o.centre_at(t_s);
        let seg = pts
            .windows(2)
            .position(|w| {
                let h = (w[1].y - w[0].y).atan2(w[1].x - w[0].x);
                (h - o.yaw_rad).abs() < 1e-4
            })
            .expect("a box follows a segment");
        let (a, b) = (pts[seg], pts[seg + 1]);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let l = (dx * dx + dy * dy).sqrt();
        let lateral = (dx * (c.y - a.y) - dy * (c.x - a.x)) / l;
        let open = half + lateral.abs() - o.size_y_m / 2.0;
        let behind = half - lateral.abs() - o.size_y_m / 2.0;
        (open, behind)
    }

    #[test]
    fn a_family_leaves_every_gap_it_says_and_closes_one_case_in_ten() {
        let f = Family::new(5, FEASIBLE_GAP_M).expect("a family");
        let n = 600;
        let (mut closed, mut loaded, mut moving) = (0, 0, 0);
        let mut shapes = std::collections::BTreeMap::new();
        let mut narrowest_open = f64::INFINITY;
        for k in 0..n {
            let c = f.case(k);
            let s = c.scenario();
            assert_eq!(s.name, c.name);
            assert_eq!(c, f.case(k), "the same index, the same case");
            assert_eq!(s.robot.loaded, c.loaded, "{}", c.yaml);
            assert_eq!(s.expect == crate::Expect::Failure, c.closed, "{}", c.yaml);
            let truck = forklift::Footprint::for_load(c.loaded).width_m;
            let need = if c.loaded {
                FEASIBLE_GAP_LOADED_M
            } else {
                FEASIBLE_GAP_M
            };
            // Every box, measured from the scenario: the gap on its open side at least what the
            // case says is its narrowest, the room behind it too narrow for the truck; parked
            // boxes where they park.
            let mut least = s.corridor.width_m;
            for o in &s.obstacles {
                let t = match &o.motion {
                    crate::Motion::Static(_) => 0.0,
                    crate::Motion::Waypoints(w) => w[1].t_s,
                };
                let (a, b) = gaps_beside(&s, o, t);
                let (way, other) = (a.max(b), a.min(b));
                assert!(
                    other < truck - 0.05 + 1e-6,
                    "{}: {other} m behind\n{}",
                    c.name,
                    c.yaml
                );
                least = least.min(way);
            }
            assert!(
                (least - c.narrowest_gap_m).abs() < 2e-3,
                "{}: {least} vs {}\n{}",
                c.name,
                c.narrowest_gap_m,
                c.yaml
            );
            if c.closed {
                closed += 1;
                assert!(least < truck, "{}: closed with {least}", c.name);
            } else {
                assert!(
                    least >= need - 1e-3,
                    "{}: {least} < {need}\n{}",
                    c.name,
                    c.yaml
                );
                narrowest_open = narrowest_open.min(least);
            }
            loaded += usize::from(c.loaded);
            moving += usize::from(c.moving_box);
            *shapes.entry(format!("{:?}", c.shape)).or_insert(0) += 1;
        }
        assert!((40..=80).contains(&closed), "{closed} closed of {n}");
        assert!((110..=190).contains(&loaded), "{loaded} loaded of {n}");
        assert!(moving >= 8, "{moving} moving boxes");
        assert_eq!(shapes.len(), 3, "{shapes:?}");
        assert!(narrowest_open < FEASIBLE_GAP_M + 0.02, "{narrowest_open}");
        // Another seed, another family; a wider minimum is kept.
        assert_ne!(Family::new(6, 1.2).unwrap().case(0).yaml, f.case(0).yaml);
        let wide = Family::new(5, 1.6).unwrap();
        assert!(
            (0..200)
                .map(|k| wide.case(k))
                .filter(|c| !c.closed)
                .all(|c| c.narrowest_gap_m >= 1.6 - 1e-3)
        );
    }

    #[test]
    fn a_minimum_gap_the_truck_does_not_fit_with_its_clearance_is_refused() {
        for bad in [1.1, -1.0, 0.0, f64::NAN, 2.1] {
            let e = Family::new(1, bad).expect_err("refused");
            assert!(
                e.to_string()
                    .starts_with("--min-gap must be a number of metres from 1.2"),
                "{e}"
            );
        }
        assert!(Family::new(1, 1.2).is_ok());
        assert!((FEASIBLE_GAP_M - 1.2).abs() < 1e-12);
        assert!((FEASIBLE_GAP_LOADED_M - 1.3).abs() < 1e-12);
    }
}
