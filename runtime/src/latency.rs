//! Control-loop latency as a node sees it: the wall time from one of its outputs going out to an
//! input coming back with the same stamp. Every message carries the stamp of the tick that caused
//! it (design: time comes from messages), so the bridge's `cmd` carries the stamp of the `scan` and
//! `pose` it answers: the delay between the two is the whole stack's latency, all hops included.
//!
//! Memory is bounded whatever the run's length: a ring of the last stamps sent and a histogram
//! with fixed buckets.

use std::time::Instant;

/// Stamps sent recently and when: enough for a loop that answers within [`StampRing::LEN`] ticks.
#[derive(Debug)]
pub struct StampRing {
    slots: [(u64, Option<Instant>); Self::LEN],
    next: usize,
}

impl Default for StampRing {
    fn default() -> Self {
        Self {
            slots: [(0, None); Self::LEN],
            next: 0,
        }
    }
}

impl StampRing {
    /// How many distinct stamps are remembered.
    pub const LEN: usize = 64;

    /// Notes that a message stamped `stamp_ns` went out at `at` (the first time per stamp counts).
    pub fn sent(&mut self, stamp_ns: u64, at: Instant) {
        if self.when(stamp_ns).is_some() {
            return;
        }
        self.slots[self.next] = (stamp_ns, Some(at));
        self.next = (self.next + 1) % Self::LEN;
    }

    /// When a message stamped `stamp_ns` went out, if it is still remembered.
    pub fn when(&self, stamp_ns: u64) -> Option<Instant> {
        self.slots
            .iter()
            .find(|s| s.0 == stamp_ns && s.1.is_some())
            .and_then(|s| s.1)
    }
}

/// A latency histogram: 1 µs buckets up to [`Histogram::MAX_US`], and one bucket above.
#[derive(Debug, Clone)]
pub struct Histogram {
    buckets: Vec<u32>,
    n: u64,
    max_us: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            buckets: vec![0; Self::MAX_US as usize + 1],
            n: 0,
            max_us: 0,
        }
    }
}

impl Histogram {
    /// The largest latency told apart, µs; anything slower counts as this.
    pub const MAX_US: u64 = 50_000;

    /// Records one latency.
    pub fn record_us(&mut self, us: u64) {
        let i = us.min(Self::MAX_US) as usize;
        self.buckets[i] = self.buckets[i].saturating_add(1);
        self.n += 1;
        self.max_us = self.max_us.max(us);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// The `q`-quantile (0..=1), µs: the smallest bucket with at least `q·n` samples at or below
    /// it. `None` when empty.
    pub fn quantile_us(&self, q: f64) -> Option<u64> {
        if self.n == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (us, &c) in self.buckets.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return Some(us as u64);
            }
        }
        Some(Self::MAX_US)
    }

    /// The slowest latency seen, µs.
    pub fn max_us(&self) -> u64 {
        self.max_us
    }

    /// `{"n", "p50_us", "p99_us", "max_us"}`.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "n": self.n,
            "p50_us": self.quantile_us(0.5),
            "p99_us": self.quantile_us(0.99),
            "max_us": self.max_us,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn quantiles_of_a_known_sample() {
        let mut h = Histogram::default();
        for us in 1..=100 {
            h.record_us(us);
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.quantile_us(0.5), Some(50));
        assert_eq!(h.quantile_us(0.99), Some(99));
        assert_eq!(h.quantile_us(1.0), Some(100));
        assert_eq!(h.max_us(), 100);
        h.record_us(1_000_000);
        assert_eq!(h.quantile_us(1.0), Some(Histogram::MAX_US));
        assert_eq!(h.max_us(), 1_000_000);
        assert_eq!(Histogram::default().quantile_us(0.5), None);
    }

    #[test]
    fn the_ring_keeps_the_first_time_per_stamp_and_forgets_old_ones() {
        let t0 = Instant::now();
        let mut r = StampRing::default();
        r.sent(7, t0);
        r.sent(7, t0 + Duration::from_millis(1)); // pose after scan, same tick
        assert_eq!(r.when(7), Some(t0));
        for s in 100..100 + StampRing::LEN as u64 {
            r.sent(s, t0);
        }
        assert_eq!(r.when(7), None, "older than the ring");
        assert_eq!(r.when(100), Some(t0));
    }
}
