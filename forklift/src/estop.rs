//! The emergency stop's latch: one rule for every stage that obeys the truck's stop circuit (the
//! safety layer, the CAN bridge). Engaged, the truck stops; released, it still does; only a press
//! of the reset button after the release lets it drive again (ISO 3691-4: no automatic restart
//! after an emergency stop). Nothing times out.

/// Where the emergency stop stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Latch {
    /// No emergency stop since the start or the last reset.
    #[default]
    Clear,
    /// Engaged: the stop circuit is open.
    Engaged,
    /// Released, not yet reset: still stopped.
    Released,
}

/// The latch and the reset button's last state (a press counts on its rising edge).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmergencyLatch {
    latch: Latch,
    reset_was: bool,
}

impl EmergencyLatch {
    /// The circuit as last reported: `engaged` latches; once released, `reset` rising from the
    /// report before clears it. A press while engaged, or one held through the release, clears
    /// nothing. Returns the latch.
    pub fn report(&mut self, engaged: bool, reset: bool) -> Latch {
        let pressed = reset && !self.reset_was;
        self.reset_was = reset;
        self.latch = match (self.latch, engaged) {
            (_, true) => Latch::Engaged,
            (Latch::Engaged, false) => Latch::Released,
            (Latch::Released, false) if pressed => Latch::Clear,
            (l, false) => l,
        };
        self.latch
    }

    /// Where it stands.
    pub fn latch(&self) -> Latch {
        self.latch
    }

    /// Whether the truck must stand (engaged, or released and not reset).
    pub fn holds(&self) -> bool {
        self.latch != Latch::Clear
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_press_after_the_release_clears_the_stop() {
        let mut l = EmergencyLatch::default();
        assert_eq!(l.report(false, true), Latch::Clear);
        assert_eq!(l.report(true, false), Latch::Engaged);
        // Pressed while engaged, and held through the release: nothing.
        assert_eq!(l.report(true, true), Latch::Engaged);
        assert_eq!(l.report(false, true), Latch::Released);
        assert_eq!(l.report(false, true), Latch::Released);
        assert_eq!(l.report(false, false), Latch::Released);
        assert!(l.holds());
        assert_eq!(l.report(false, true), Latch::Clear);
        assert!(!l.holds());
        // Engaged again while the button is held: a new stop.
        assert_eq!(l.report(true, true), Latch::Engaged);
    }
}
