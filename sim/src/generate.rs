//! Seeded random scenarios: straight corridors with boxes a forklift fits past, for measuring
//! the stack over many cases rather than the few shipped ones.
//!
//! [`corridor`]`(seed)`: a corridor 20–30 m long and 2.6–3.5 m wide with walls, one to three
//! boxes (0.4–0.9 m a side), each leaving a free gap of at least 1.3 m on one side (the 0.80 m
//! forklift with 0.25 m a side), boxes on opposite sides at least 4 m apart along the corridor,
//! a cruise speed of 0.6–1.0 m/s and lidar range noise of 0.02 m. The same seed gives the same
//! scenario, on any machine.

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
    let text = corridor_yaml(seed);
    match Scenario::from_source(Source::new(format!("corridor_{seed}.yml"), text)) {
        Ok(s) => s,
        // The generator writes only what the format takes: a refusal is a bug here, with the
        // text to show for it.
        Err(e) => panic!(
            "generated scenario {seed} refused: {e}\n{}",
            corridor_yaml(seed)
        ),
    }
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
}
