//! How a node's ticks kept pace with the wall clock: above real time a simulated world waits for
//! the stack's answer before it steps ([`flow::Operator::awaiting`]), so `--speed` is the
//! fastest pace allowed, not a deadline. What it achieved goes into the run's report and, when
//! it falls well below what was asked, on the terminal while the run goes on.

use std::time::{Duration, Instant};

/// How often the pace is looked at for the terminal line.
const WINDOW: Duration = Duration::from_secs(5);

/// Below this fraction of the pace asked, over one [`WINDOW`], the terminal hears of it.
const SLOW_FRACTION: f64 = 0.5;

/// A node's ticks against the wall clock.
#[derive(Debug)]
pub(crate) struct Pace {
    asked: f64,
    tick: Duration,
    first: Option<Instant>,
    last: Option<Instant>,
    ticks: u64,
    ticks_waited: u64,
    waited: Duration,
    /// (start, ticks, ticks waited) of the window the terminal line looks at.
    window: Option<(Instant, u64, u64)>,
}

impl Pace {
    /// A node asked to run `asked` times faster than real time, ticking every `tick` of graph
    /// time.
    pub(crate) fn new(asked: f64, tick: Duration) -> Self {
        Self {
            asked,
            tick,
            first: None,
            last: None,
            ticks: 0,
            ticks_waited: 0,
            waited: Duration::ZERO,
            window: None,
        }
    }

    /// Whether the executor lets a source wait for its answer: only above real time. At 1× the
    /// truck's timing is the point, deadline misses included.
    pub(crate) fn waits(&self) -> bool {
        self.asked > 1.0
    }

    /// A tick at `at`, after waiting `waited` past when it was due for the source's answer
    /// (zero: it did not wait).
    pub(crate) fn tick(&mut self, at: Instant, waited: Duration) {
        self.first.get_or_insert(at);
        self.last = Some(at);
        self.ticks += 1;
        if !waited.is_zero() {
            self.ticks_waited += 1;
            self.waited += waited;
        }
    }

    /// The pace achieved between `from` and `to` over `ticks` ticks, × real time.
    fn achieved(&self, ticks: u64, span: Duration) -> Option<f64> {
        let s = span.as_secs_f64();
        (ticks > 0 && s > 0.0).then(|| ticks as f64 * self.tick.as_secs_f64() / s)
    }

    /// The line for the terminal, once per [`WINDOW`] of wall time, when the ticks of that
    /// window came at less than half the pace asked, for a source that waits for its answers
    /// (the other nodes follow it).
    pub(crate) fn slow_line(&mut self, now: Instant) -> Option<String> {
        if self.ticks_waited == 0 || !self.waits() {
            return None;
        }
        let (start, ticks, waited) =
            *self
                .window
                .get_or_insert((now, self.ticks, self.ticks_waited));
        let span = now.saturating_duration_since(start);
        if span < WINDOW {
            return None;
        }
        self.window = Some((now, self.ticks, self.ticks_waited));
        let (n, w) = (self.ticks - ticks, self.ticks_waited - waited);
        let pace = self.achieved(n, span)?;
        (pace < SLOW_FRACTION * self.asked).then(|| {
            format!(
                "pace {pace:.1}× of {}× asked over the last {} s ({w} of {n} ticks waited for the stack): this computer is slower than the pace asked; the simulated world keeps to the stack's",
                self.asked,
                WINDOW.as_secs()
            )
        })
    }

    /// `{"asked", "achieved", "ticks", "ticks_waited", "waited_s"}`: the pace over the whole run
    /// (`achieved` null before a second tick).
    pub(crate) fn json(&self) -> serde_json::Value {
        let achieved = match (self.first, self.last) {
            (Some(a), Some(b)) => self.achieved(self.ticks.saturating_sub(1), b - a),
            _ => None,
        };
        serde_json::json!({
            "asked": self.asked,
            "achieved": achieved.map(|x| (x * 10.0).round() / 10.0),
            "ticks": self.ticks,
            "ticks_waited": self.ticks_waited,
            "waited_s": (self.waited.as_secs_f64() * 1e3).round() / 1e3,
        })
    }
}

/// The pace line of a run's report (`forkflow run`), from [`Pace::json`]: e.g. `14.2× of 20×
/// asked; 312 of 420 ticks waited for the stack, 3.104 s in all`.
pub fn describe(p: &serde_json::Value) -> Option<String> {
    let asked = p["asked"].as_f64()?;
    let achieved = p["achieved"].as_f64()?;
    let waited = p["ticks_waited"].as_u64().unwrap_or(0);
    let mut line = format!("{achieved:.1}× of {asked}× asked");
    if waited > 0 {
        line += &format!(
            "; {waited} of {} ticks waited for the stack, {:.3} s in all",
            p["ticks"].as_u64().unwrap_or(0),
            p["waited_s"].as_f64().unwrap_or(0.0)
        );
    } else if asked > 1.0 {
        line += "; no tick waited for the stack";
    }
    Some(line)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pace_achieved_is_graph_time_over_wall_time_and_the_waits_are_counted() {
        // 20× asked, 50 ms ticks: 2.5 ms apart at pace; here 11 ticks over 100 ms of wall time
        // (10 intervals of 10 ms = 0.5 s of graph time: 5×), three of them after waiting.
        let mut p = Pace::new(20.0, Duration::from_millis(50));
        let t0 = Instant::now();
        for k in 0..11u32 {
            let waited = if k % 4 == 1 {
                Duration::from_millis(7)
            } else {
                Duration::ZERO
            };
            p.tick(t0 + Duration::from_millis(10) * k, waited);
        }
        let j = p.json();
        assert_eq!(j["achieved"], 5.0);
        assert_eq!(j["ticks"], 11);
        assert_eq!(j["ticks_waited"], 3);
        assert_eq!(j["waited_s"], 0.021);
        assert_eq!(
            describe(&j).as_deref(),
            Some("5.0× of 20× asked; 3 of 11 ticks waited for the stack, 0.021 s in all")
        );
        // Nothing waits at real time.
        assert!(p.waits());
        assert!(!Pace::new(1.0, Duration::from_millis(50)).waits());
    }

    #[test]
    fn the_terminal_hears_of_a_slow_pace_once_a_window_from_a_source_that_waits() {
        let tick = Duration::from_millis(50);
        let t0 = Instant::now();
        // A node that never waited (it follows the source) says nothing, however slow.
        let mut follower = Pace::new(20.0, tick);
        for k in 1..=400u32 {
            follower.tick(t0 + Duration::from_micros(12_500) * k, Duration::ZERO);
        }
        assert_eq!(follower.slow_line(t0), None);
        assert_eq!(follower.slow_line(t0 + WINDOW * 2), None);
        let mut p = Pace::new(20.0, tick);
        p.tick(t0, Duration::from_millis(1));
        assert_eq!(p.slow_line(t0), None); // the window opens
        // 5 s at 4× (a tick every 12.5 ms), every tick waited.
        for k in 1..=400u32 {
            p.tick(
                t0 + Duration::from_micros(12_500) * k,
                Duration::from_millis(10),
            );
        }
        assert_eq!(p.slow_line(t0 + Duration::from_secs(4)), None);
        let line = p.slow_line(t0 + WINDOW).expect("a slow window is said");
        assert!(
            line.starts_with("pace 4.0× of 20× asked over the last 5 s (400 of 400 ticks waited"),
            "{line}"
        );
        // The next window at 15× (a tick every 3.33 ms): above half the pace asked, silent.
        let t1 = t0 + WINDOW;
        for k in 1..=1500u32 {
            p.tick(t1 + Duration::from_micros(3_333) * k, Duration::ZERO);
        }
        assert_eq!(p.slow_line(t1 + WINDOW), None);
    }
}
