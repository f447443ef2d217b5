//! Exact Euclidean distance transform in linear time (Felzenszwalb & Huttenlocher, "Distance
//! Transforms of Sampled Functions", 2012).
//!
//! For every cell, the squared distance, in cells², from its centre to the centre of the nearest
//! *site* (here: a lethal cell). The 2D transform is two passes of the 1D one, one along each
//! axis; each pass is `O(n)`, so the whole grid costs `O(width · height)` whatever the number of
//! sites.
//!
//! - The first pass (along columns) transforms the 0/∞ indicator of the sites. For such a
//!   function the lower envelope of the parabolas rooted at the sites is just the squared
//!   distance to the nearest site of the column, which two sweeps give (down, then up). The sweeps
//!   run over whole rows at a time, so they read memory in order and vectorise.
//! - The second pass (along rows) is Felzenszwalb–Huttenlocher's lower envelope of the parabolas
//!   `(q − p)² + f(p)` over the first pass's result `f`, row by row, in memory order. It is
//!   split at the sites of the row: a cell between two sites only needs the parabolas between
//!   them, so a run of sites (a wide obstacle, the corridor's outside) costs nothing but zeros.
//!
//! The order of the axes does not change the result (the squared distance separates into its x
//! and y parts). Everything is integer: squared distances between cell centres are integers, and
//! the envelope's breakpoints, ratios of small integers, are compared by cross-multiplying, so the
//! result is exact (for grids up to 46 340 cells a side, where squared distances fit in a `u32`;
//! beyond, they saturate).

/// The squared distance of a cell when the grid has no site at all.
pub const NO_SITE: u32 = u32::MAX;

/// Scratch buffers for [`DistanceTransform::compute`], sized for one grid; reuse it between calls
/// so that a transform allocates nothing.
#[derive(Debug, Clone)]
pub struct DistanceTransform {
    width: usize,
    height: usize,
    f: Vec<u32>,
    v: Vec<u32>,
    z_num: Vec<i64>,
    z_den: Vec<i64>,
}

impl DistanceTransform {
    /// Buffers for a `width × height` grid.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            f: vec![0; width],
            v: vec![0; width],
            z_num: vec![0; width + 1],
            z_den: vec![1; width + 1],
        }
    }

    /// Width of the grid these buffers are for.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height of the grid these buffers are for.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Writes into `out` (row-major, like `sites`) the squared distance in cells² from each cell
    /// centre to the nearest cell centre where `sites` is true; [`NO_SITE`] everywhere if there
    /// is none.
    ///
    /// # Panics
    /// If `sites` or `out` does not hold exactly `width × height` cells.
    pub fn compute(&mut self, sites: &[bool], out: &mut [u32]) {
        let (w, h) = (self.width, self.height);
        assert_eq!(sites.len(), w * h, "sites must hold width × height cells");
        assert_eq!(out.len(), w * h, "out must hold width × height cells");
        if w == 0 || h == 0 {
            return;
        }
        // Pass 1, along columns: distance in cells to the nearest site of the column (`FAR` or
        // more while none is known: FAR + the cells since the top), down then up, a whole row at
        // a time. Branch-free, so that it vectorises; every value stays below 2³¹ (a column is
        // shorter than 2³⁰ cells), so the comparisons can be the signed ones every x86-64 has.
        const FAR: u32 = 1 << 30;
        let keep = |s: bool| u32::from(s).wrapping_sub(1); // 0 on a site, all ones elsewhere
        for (o, &s) in out[..w].iter_mut().zip(&sites[..w]) {
            *o = FAR & keep(s);
        }
        for y in 1..h {
            let (above, rest) = out[(y - 1) * w..].split_at_mut(w);
            for ((o, &a), &s) in rest[..w]
                .iter_mut()
                .zip(above.iter())
                .zip(&sites[y * w..(y + 1) * w])
            {
                *o = (a + 1) & keep(s);
            }
        }
        for y in (0..h - 1).rev() {
            let (row, below) = out[y * w..].split_at_mut(w);
            for (o, &b) in row.iter_mut().zip(&below[..w]) {
                *o = (*o as i32).min(b as i32 + 1) as u32;
            }
        }
        // Pass 2, along rows: the lower envelope of parabolas over the squared column distances.
        // A row of sites only is all zeros already.
        for (row, s) in out.chunks_exact_mut(w).zip(sites.chunks_exact(w)) {
            let row_sites = s.iter().map(|&s| usize::from(s)).sum::<usize>();
            if row_sites == w {
                continue;
            }
            for (f, &g) in self.f.iter_mut().zip(row.iter()) {
                // g² exactly up to 65 535, saturated beyond (as the row pass saturates).
                let gi = g as i32;
                *f = if gi >= FAR as i32 {
                    NO_SITE
                } else if gi > 65_535 {
                    NO_SITE - 1
                } else {
                    g.wrapping_mul(g)
                };
            }
            if row_sites == 0 {
                // No site in the row: one gap, the whole row.
                transform_1d(&self.f, row, &mut self.v, &mut self.z_num, &mut self.z_den);
            } else {
                self.row_pass(row);
            }
        }
    }

    /// The 1D transform of `self.f` into `d`, one gap between sites of the row at a time.
    ///
    /// A cell between two sites of the row (`f = 0`) at `a < q < b` is nearer to `a` than to any
    /// `p < a` (`(q − p)² + f(p) > (q − a)²`), and likewise for `b`: the envelope of each gap only
    /// needs the parabolas from `a` to `b`. Runs of sites (wide obstacles, the corridor's outside)
    /// then cost nothing but their zeros.
    fn row_pass(&mut self, d: &mut [u32]) {
        let f = &self.f;
        let n = f.len();
        let mut q = 0;
        while q < n {
            let start = q;
            if f[q] == 0 {
                while q < n && f[q] == 0 {
                    q += 1;
                }
                d[start..q].fill(0);
            } else {
                while q < n && f[q] != 0 {
                    q += 1;
                }
                // The gap start..q, with the sites that bound it (if any) on either side.
                let a = start.saturating_sub(1);
                let b = q.min(n - 1);
                transform_1d(
                    &f[a..=b],
                    &mut d[a..=b],
                    &mut self.v,
                    &mut self.z_num,
                    &mut self.z_den,
                );
            }
        }
    }
}

/// Felzenszwalb–Huttenlocher's 1D transform: `d[q] = min over p of (q − p)² + f[p]`, with
/// [`NO_SITE`] as +∞ (such samples root no parabola). `v` (length ≥ n) holds the envelope's
/// parabolas; parabola `j ≥ 1` is lowest from `z_num[j] / z_den[j]` on (`z_den > 0`), parabola 0
/// from −∞, the last one up to +∞.
fn transform_1d(f: &[u32], d: &mut [u32], v: &mut [u32], z_num: &mut [i64], z_den: &mut [i64]) {
    let n = f.len();
    // Index of the rightmost parabola of the envelope, once there is one.
    let mut k: Option<usize> = None;
    for (q, &fq) in f.iter().enumerate() {
        if fq == NO_SITE {
            continue;
        }
        let hq = i64::from(fq) + (q * q) as i64;
        let Some(mut kk) = k else {
            v[0] = q as u32;
            k = Some(0);
            continue;
        };
        // Where the new parabola crosses the last one, s = num / den, and pop those it hides
        // (crossing left of where they start).
        let (num, den) = loop {
            let p = v[kk] as usize;
            let hp = i64::from(f[p]) + (p * p) as i64;
            let (num, den) = (hq - hp, 2 * (q - p) as i64);
            if kk == 0 || num * z_den[kk] > z_num[kk] * den {
                break (num, den);
            }
            kk -= 1;
        };
        kk += 1;
        v[kk] = q as u32;
        z_num[kk] = num;
        z_den[kk] = den;
        k = Some(kk);
    }
    let Some(last) = k else {
        d[..n].fill(NO_SITE);
        return;
    };
    let mut j = 0;
    for (q, dq) in d[..n].iter_mut().enumerate() {
        let qi = q as i64;
        while j < last && z_num[j + 1] < qi * z_den[j + 1] {
            j += 1;
        }
        let p = v[j] as usize;
        let dist = q.abs_diff(p) as u64;
        *dq = (dist * dist + u64::from(f[p])).min(u64::from(NO_SITE - 1)) as u32;
    }
}

/// The squared distance transform of a `width × height` grid of `sites`, in a new vector (see
/// [`DistanceTransform::compute`]; reuse one of those in a loop).
///
/// # Panics
/// If `sites` does not hold exactly `width × height` cells.
pub fn squared_edt(sites: &[bool], width: usize, height: usize) -> Vec<u32> {
    let mut out = vec![0; width * height];
    DistanceTransform::new(width, height).compute(sites, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};

    fn brute(sites: &[bool], w: usize, h: usize) -> Vec<u32> {
        let pts: Vec<(usize, usize)> = (0..w * h)
            .filter(|&i| sites[i])
            .map(|i| (i % w, i / w))
            .collect();
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                pts.iter()
                    .map(|&(px, py)| {
                        let (dx, dy) = (x.abs_diff(px) as u32, y.abs_diff(py) as u32);
                        dx * dx + dy * dy
                    })
                    .min()
                    .unwrap_or(NO_SITE)
            })
            .collect()
    }

    #[test]
    fn by_hand() {
        // One site at (1, 1) of a 4 × 3 grid.
        let mut s = vec![false; 12];
        s[4 + 1] = true;
        assert_eq!(squared_edt(&s, 4, 3), [2, 1, 2, 5, 1, 0, 1, 4, 2, 1, 2, 5]);
        // No site; every cell a site.
        assert_eq!(squared_edt(&[false; 6], 3, 2), [NO_SITE; 6]);
        assert_eq!(squared_edt(&[true; 6], 2, 3), [0; 6]);
        // 1 × 1, 1 × n, n × 1.
        assert_eq!(squared_edt(&[true], 1, 1), [0]);
        assert_eq!(
            squared_edt(&[false, false, true, false, false, false], 6, 1),
            [4, 1, 0, 1, 4, 9]
        );
        assert_eq!(
            squared_edt(&[false, true, false, false], 1, 4),
            [1, 0, 1, 4]
        );
    }

    #[test]
    fn matches_brute_force_on_random_grids() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(42);
        let sizes = [
            (1, 1),
            (1, 9),
            (9, 1),
            (2, 2),
            (13, 7),
            (7, 13),
            (32, 32),
            (61, 45),
            (200, 3),
        ];
        let densities = [0.0, 0.002, 0.02, 0.1, 0.5, 0.9, 1.0];
        for &(w, h) in &sizes {
            for &p in &densities {
                for _ in 0..4 {
                    let sites: Vec<bool> = (0..w * h).map(|_| rng.random_bool(p)).collect();
                    assert_eq!(
                        squared_edt(&sites, w, h),
                        brute(&sites, w, h),
                        "{w} × {h}, density {p}"
                    );
                }
            }
        }
    }

    #[test]
    fn one_far_site_on_a_full_size_grid() {
        // A single site in a corner of 200 × 200: the far corner is 199² + 199² away.
        let mut s = vec![false; 200 * 200];
        s[0] = true;
        let d = squared_edt(&s, 200, 200);
        assert_eq!(d[200 * 200 - 1], 2 * 199 * 199);
        assert_eq!(d[199], 199 * 199);
        assert_eq!(d[150 * 200 + 80], 150 * 150 + 80 * 80);
    }

    #[test]
    fn buffers_are_reusable() {
        let mut t = DistanceTransform::new(5, 4);
        let mut out = vec![0; 20];
        let mut a = vec![false; 20];
        a[7] = true;
        t.compute(&a, &mut out);
        assert_eq!(out, brute(&a, 5, 4));
        t.compute(&[false; 20], &mut out);
        assert_eq!(out, [NO_SITE; 20]);
    }

    proptest! {
        #[test]
        fn matches_brute_force(
            w in 1usize..24,
            h in 1usize..24,
            seed in any::<u64>(),
            density in 0.0f64..1.0,
        ) {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let sites: Vec<bool> = (0..w * h).map(|_| rng.random_bool(density)).collect();
            prop_assert_eq!(squared_edt(&sites, w, h), brute(&sites, w, h));
        }
    }
}
