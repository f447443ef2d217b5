//! The rolling window's geometry, dirty bounds, and shifting cell data by whole cells.

use msgs::Point2;

/// Where the window lies: its origin as a whole number of cells, so that cells stay aligned with
/// the world when it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Window {
    /// World index of cell (0, 0): its lower corner is `origin_cell · resolution`.
    pub origin_cell: (i64, i64),
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Side of a cell, m.
    pub resolution_m: f64,
}

impl Window {
    /// World position of the lower corner of cell (0, 0).
    pub fn origin(&self) -> Point2 {
        Point2::new(
            self.origin_cell.0 as f64 * self.resolution_m,
            self.origin_cell.1 as f64 * self.resolution_m,
        )
    }

    /// The origin cell of the window of this size centred on `p`: `p`'s cell is cell
    /// `(width / 2, height / 2)`.
    pub fn origin_cell_centred_on(&self, p: Point2) -> (i64, i64) {
        let cx = (p.x / self.resolution_m).floor() as i64;
        let cy = (p.y / self.resolution_m).floor() as i64;
        // Saturating: a pose of ±1e300 m must not overflow (it only resets the window).
        (
            cx.saturating_sub(i64::from(self.width / 2)),
            cy.saturating_sub(i64::from(self.height / 2)),
        )
    }

    /// `p` in cell units: `(0, 0)` is the lower corner of cell (0, 0), `(width, height)` the upper
    /// corner of the last cell. Same arithmetic as [`msgs::CostGrid::cell_of`].
    #[inline]
    pub fn in_cells(&self, p: Point2) -> (f64, f64) {
        let o = self.origin();
        (
            (p.x - o.x) / self.resolution_m,
            (p.y - o.y) / self.resolution_m,
        )
    }

    /// The cell holding `p`, if inside.
    #[inline]
    pub fn cell_of(&self, p: Point2) -> Option<(u32, u32)> {
        self.cell_at(self.in_cells(p))
    }

    /// The cell holding the point `(fx, fy)` in cell units ([`Window::in_cells`]), if inside.
    #[inline]
    pub fn cell_at(&self, (fx, fy): (f64, f64)) -> Option<(u32, u32)> {
        if !(fx >= 0.0 && fy >= 0.0 && fx < f64::from(self.width) && fy < f64::from(self.height)) {
            return None;
        }
        let (ix, iy) = (fx as u32, fy as u32);
        (ix < self.width && iy < self.height).then_some((ix, iy))
    }

    /// World position of the centre of cell `(ix, iy)`. Same arithmetic as
    /// [`msgs::CostGrid::cell_centre`].
    #[inline]
    pub fn cell_centre(&self, ix: u32, iy: u32) -> Point2 {
        let o = self.origin();
        Point2::new(
            o.x + (f64::from(ix) + 0.5) * self.resolution_m,
            o.y + (f64::from(iy) + 0.5) * self.resolution_m,
        )
    }

    /// Row-major index of cell `(ix, iy)`.
    #[inline]
    pub fn index(&self, ix: u32, iy: u32) -> usize {
        iy as usize * self.width as usize + ix as usize
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// A rectangle of cells, `x0..=x1` × `y0..=y1`; empty when `x0 > x1`. Nav2's dirty bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Bounds {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Bounds {
    /// No cell.
    pub const EMPTY: Self = Self {
        x0: u32::MAX,
        y0: u32::MAX,
        x1: 0,
        y1: 0,
    };

    /// Every cell of `w`.
    pub fn all(w: &Window) -> Self {
        if w.width == 0 || w.height == 0 {
            return Self::EMPTY;
        }
        Self {
            x0: 0,
            y0: 0,
            x1: w.width - 1,
            y1: w.height - 1,
        }
    }

    /// Whether it holds no cell.
    pub fn is_empty(&self) -> bool {
        self.x0 > self.x1 || self.y0 > self.y1
    }

    /// Grows to hold cell `(ix, iy)`.
    #[inline]
    pub fn add(&mut self, ix: u32, iy: u32) {
        self.x0 = self.x0.min(ix);
        self.y0 = self.y0.min(iy);
        self.x1 = self.x1.max(ix);
        self.y1 = self.y1.max(iy);
    }

    /// Grows to hold `other`.
    pub fn union(&mut self, other: Bounds) {
        if !other.is_empty() {
            self.add(other.x0, other.y0);
            self.add(other.x1, other.y1);
        }
    }
}

/// Shifts row-major `width × height` cell data so that new cell `(ix, iy)` holds old cell
/// `(ix + dx, iy + dy)`; cells with no old counterpart get `fill`. This is what moving a window's
/// origin by `(dx, dy)` cells does to world-aligned data.
pub(crate) fn shift<T: Copy>(data: &mut [T], width: u32, height: u32, dx: i64, dy: i64, fill: T) {
    let (w, h) = (i64::from(width), i64::from(height));
    if dx.unsigned_abs() >= u64::from(width) || dy.unsigned_abs() >= u64::from(height) {
        data.fill(fill);
        return;
    }
    let wu = width as usize;
    // Columns kept: new x in [dst0, dst0 + keep), from old x in [src0, src0 + keep).
    let keep = (w - dx.abs()) as usize;
    let (src0, dst0) = if dx >= 0 {
        (dx as usize, 0)
    } else {
        (0, (-dx) as usize)
    };
    let move_row = |data: &mut [T], new_y: i64| {
        let old_y = new_y + dy;
        let row = new_y as usize * wu;
        if old_y < 0 || old_y >= h {
            data[row..row + wu].fill(fill);
            return;
        }
        let src = old_y as usize * wu + src0;
        data.copy_within(src..src + keep, row + dst0);
        data[row..row + dst0].fill(fill);
        data[row + dst0 + keep..row + wu].fill(fill);
    };
    // Read each old row before it is overwritten: ascending when rows come from above.
    if dy >= 0 {
        for y in 0..h {
            move_row(data, y);
        }
    } else {
        for y in (0..h).rev() {
            move_row(data, y);
        }
    }
}

/// The cells of the new window that the old one did not cover after a shift of `(dx, dy)`: up to
/// two rectangles (a band of columns and a band of rows; they may overlap).
pub(crate) fn entered(w: &Window, dx: i64, dy: i64) -> [Bounds; 2] {
    let (wi, hi) = (i64::from(w.width), i64::from(w.height));
    if dx.unsigned_abs() >= u64::from(w.width) || dy.unsigned_abs() >= u64::from(w.height) {
        return [Bounds::all(w), Bounds::EMPTY];
    }
    let all = Bounds::all(w);
    let cols = match dx {
        0 => Bounds::EMPTY,
        d if d > 0 => Bounds {
            x0: (wi - d) as u32,
            ..all
        },
        d => Bounds {
            x1: (-d - 1) as u32,
            ..all
        },
    };
    let rows = match dy {
        0 => Bounds::EMPTY,
        d if d > 0 => Bounds {
            y0: (hi - d) as u32,
            ..all
        },
        d => Bounds {
            y1: (-d - 1) as u32,
            ..all
        },
    };
    [cols, rows]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(old: &[i32], w: u32, h: u32, dx: i64, dy: i64) -> Vec<i32> {
        let mut out = vec![-1; old.len()];
        for y in 0..i64::from(h) {
            for x in 0..i64::from(w) {
                let (ox, oy) = (x + dx, y + dy);
                if ox >= 0 && oy >= 0 && ox < i64::from(w) && oy < i64::from(h) {
                    out[(y * i64::from(w) + x) as usize] = old[(oy * i64::from(w) + ox) as usize];
                }
            }
        }
        out
    }

    #[test]
    fn shift_matches_naive_and_entered_covers_the_fill() {
        let (w, h) = (7u32, 5u32);
        let old: Vec<i32> = (0..(w * h) as i32).collect();
        let win = Window {
            origin_cell: (0, 0),
            width: w,
            height: h,
            resolution_m: 1.0,
        };
        for dx in -8..=8 {
            for dy in -6..=6 {
                let mut d = old.clone();
                shift(&mut d, w, h, dx, dy, -1);
                let expected = naive(&old, w, h, dx, dy);
                assert_eq!(d, expected, "dx {dx} dy {dy}");
                // Exactly the filled cells are in the entered rectangles.
                let rects = entered(&win, dx, dy);
                for y in 0..h {
                    for x in 0..w {
                        let inside = rects.iter().any(|b| {
                            !b.is_empty()
                                && (b.x0..=b.x1).contains(&x)
                                && (b.y0..=b.y1).contains(&y)
                        });
                        assert_eq!(
                            inside,
                            expected[(y * w + x) as usize] == -1,
                            "dx {dx} dy {dy} ({x}, {y})"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn window_is_centred_and_world_aligned() {
        let w = Window {
            origin_cell: (0, 0),
            width: 200,
            height: 200,
            resolution_m: 0.05,
        };
        let o = w.origin_cell_centred_on(Point2::new(1.234, -0.26));
        // 1.234 / 0.05 = 24.68 → cell 24; −0.26 / 0.05 = −5.2 → cell −6.
        assert_eq!(o, (24 - 100, -6 - 100));
        let w = Window {
            origin_cell: o,
            ..w
        };
        assert_eq!(w.cell_of(Point2::new(1.234, -0.26)), Some((100, 100)));
        let c = w.cell_centre(100, 100);
        assert!((c.x - 1.225).abs() < 1e-9 && (c.y + 0.275).abs() < 1e-9);
    }
}
