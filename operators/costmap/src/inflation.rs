//! Eq. (1) of the paper ([`msgs::cost::Inflation`]) tabulated over squared cell distances.

use msgs::cost::{self, Inflation};

/// Eq. (1) tabulated over the squared distance between cell centres, in cells²: entry `k` is
/// eq. (1) ([`Inflation::cost_at`]) at `√k · resolution`. Beyond the table the cost is 0.
///
/// Distances between cell centres are `√k` cells for integer `k`, so the table is exact, and the
/// inflation costs one lookup per cell.
#[derive(Debug, Clone)]
pub(crate) struct CostTable {
    costs: Vec<u8>,
}

impl CostTable {
    /// The table of `law`, at `resolution_m`, for squared distances up to `max_d2` cells².
    pub(crate) fn new(law: &Inflation, resolution_m: f64, max_d2: u64) -> Self {
        let mut costs = Vec::new();
        for k in 0..=max_d2 {
            let d_m = (k as f64).sqrt() * resolution_m;
            let c = law.cost_at(d_m);
            if c == cost::FREE && d_m > law.radius_m {
                // Eq. (1) does not increase with d: every farther entry is 0 too.
                break;
            }
            costs.push(c);
        }
        Self { costs }
    }

    /// The cost of a cell `√d2` cells from the nearest lethal cell.
    #[inline]
    pub(crate) fn cost(&self, d2: u32) -> u8 {
        self.costs.get(d2 as usize).copied().unwrap_or(cost::FREE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_the_function() {
        let law = Inflation::paper(0.4);
        let t = CostTable::new(&law, 0.05, 2 * 199 * 199);
        for k in 0..20_000u32 {
            let d = (k as f64).sqrt() * 0.05;
            assert_eq!(t.cost(k), law.cost_at(d), "k = {k}");
        }
        // 18 cells = 0.90 m.
        assert_eq!(t.cost(18 * 18), 154);
        assert_eq!(t.cost(u32::MAX), 0);
        // It stops at the reach: (5.94 / 0.05)² ≈ 14 100 entries.
        assert!(
            t.costs.len() < 14_200 && t.costs.len() > 14_000,
            "{}",
            t.costs.len()
        );
    }
}
