//! The corridor layer: the corridor's virtual walls as lethal cells (section 2.1).
//!
//! A cell is lethal when its centre is farther than `width_m / 2` from the corridor's centre line.
//!
//! **Ends.** The centre line's first and last segments are extended as half-lines beyond its two
//! ends: past its ends the band continues straight, it is not closed. A corridor leads from one
//! intersection to another, and the window reaches past its ends (the goal sits near the end, the
//! robot enters at the start); a cap there would be a virtual wall across the way in and out, and
//! would inflate the costs around the goal. Inside the polyline the band is the union of the
//! segments' bands (round on the outside of a bend). A centre line of one point (or of points all
//! equal) is a disc of radius `width_m / 2`; an empty one means no corridor.

use msgs::{Corridor, Point2};

use crate::grid::{Bounds, Window};

/// One piece of the centre line: `a + t·(b − a)` for `t` in `[t_lo, t_hi]` (a segment, or a
/// half-line or line at the ends).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    a: Point2,
    d: Point2,
    inv_len2: f64,
    t_lo: f64,
    t_hi: f64,
}

impl Piece {
    #[inline]
    fn dist2(&self, p: Point2) -> f64 {
        let (rx, ry) = (p.x - self.a.x, p.y - self.a.y);
        let t = ((rx * self.d.x + ry * self.d.y) * self.inv_len2).clamp(self.t_lo, self.t_hi);
        let (ex, ey) = (rx - t * self.d.x, ry - t * self.d.y);
        ex * ex + ey * ey
    }

    /// Whether every point of the piece is farther than `margin` from the box `[lo, hi]`,
    /// checked on the piece's bounding box (conservative: `false` when unsure).
    fn misses_box(&self, lo: Point2, hi: Point2, margin: f64) -> bool {
        let reach = |t: f64, c: f64| c * t.clamp(-1e12, 1e12);
        let (x0, x1) = (
            self.a.x + reach(self.t_lo, self.d.x),
            self.a.x + reach(self.t_hi, self.d.x),
        );
        let (y0, y1) = (
            self.a.y + reach(self.t_lo, self.d.y),
            self.a.y + reach(self.t_hi, self.d.y),
        );
        x0.max(x1) < lo.x - margin
            || x0.min(x1) > hi.x + margin
            || y0.max(y1) < lo.y - margin
            || y0.min(y1) > hi.y + margin
    }
}

/// The pieces of a centre line, with the open ends described in the module docs.
fn pieces(centre: &[Point2]) -> Vec<Piece> {
    let mut pts: Vec<Point2> = Vec::with_capacity(centre.len());
    for &p in centre {
        if pts.last() != Some(&p) {
            pts.push(p);
        }
    }
    match pts.len() {
        0 => Vec::new(),
        1 => vec![Piece {
            a: pts[0],
            d: Point2::new(0.0, 0.0),
            inv_len2: 0.0,
            t_lo: 0.0,
            t_hi: 0.0,
        }],
        n => {
            let last = n - 2;
            (0..=last)
                .map(|i| {
                    let (a, b) = (pts[i], pts[i + 1]);
                    let d = Point2::new(b.x - a.x, b.y - a.y);
                    Piece {
                        a,
                        d,
                        inv_len2: 1.0 / (d.x * d.x + d.y * d.y),
                        t_lo: if i == 0 { f64::NEG_INFINITY } else { 0.0 },
                        t_hi: if i == last { f64::INFINITY } else { 1.0 },
                    }
                })
                .collect()
        }
    }
}

/// Distance, m, from `p` to a corridor's centre line: the rule of the corridor layer, whose cells
/// are lethal where this exceeds `width_m / 2`.
///
/// The line's ends are open: its first and last segments go on as half-lines past the first and
/// last points, so past its ends the corridor continues straight instead of being closed by a
/// cap (a corridor runs between intersections, and a cap would be a virtual wall across the way
/// in and out, inflating the costs around a goal at the end). Between them the distance is to the
/// nearest segment (round on the outside of a bend). Repeated points count once; a single point
/// gives the distance to it (a disc); an empty line gives infinity.
pub fn distance_to_centre_line(centre: &[Point2], p: Point2) -> f64 {
    pieces(centre)
        .iter()
        .map(|s| s.dist2(p))
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// The corridor layer's cells: `true` where lethal.
#[derive(Debug, Clone)]
pub(crate) struct CorridorLayer {
    corridor: Option<Corridor>,
    pieces: Vec<Piece>,
    half_width2: f64,
    lethal: Vec<bool>,
    /// Scratch: the pieces near the cells being filled, and near one row of them.
    near: Vec<Piece>,
    row: Vec<Piece>,
}

impl CorridorLayer {
    /// A layer with no corridor, for a window of `cells` cells.
    pub fn new(cells: usize) -> Self {
        Self {
            corridor: None,
            pieces: Vec::new(),
            half_width2: 0.0,
            lethal: vec![false; cells],
            near: Vec::new(),
            row: Vec::new(),
        }
    }

    /// The cells, row-major: `true` where lethal.
    pub fn lethal(&self) -> &[bool] {
        &self.lethal
    }

    /// Brings the layer up to date after the window moved by `(dx, dy)` cells (already applied
    /// to `w`), for `corridor` (`None`, or an empty centre line: no corridor). If the corridor is
    /// the same, the cells still inside are shifted and only those that entered are computed;
    /// otherwise the layer is recomputed. Grows `dirty` by every cell that may have changed.
    pub fn update(
        &mut self,
        w: &Window,
        (dx, dy): (i64, i64),
        corridor: Option<&Corridor>,
        dirty: &mut Bounds,
    ) {
        let corridor = corridor.filter(|c| !c.centre.is_empty());
        if corridor == self.corridor.as_ref() {
            if (dx, dy) != (0, 0) {
                crate::grid::shift(&mut self.lethal, w.width, w.height, dx, dy, false);
                if self.corridor.is_some() {
                    for b in crate::grid::entered(w, dx, dy) {
                        self.fill(w, b);
                    }
                }
                dirty.union(Bounds::all(w));
            }
            return;
        }
        self.corridor = corridor.copied();
        match corridor {
            Some(c) => {
                self.pieces = pieces(&c.centre);
                let hw = 0.5 * c.width_m;
                self.half_width2 = hw * hw;
                self.fill(w, Bounds::all(w));
            }
            None => {
                self.pieces.clear();
                self.lethal.fill(false);
            }
        }
        dirty.union(Bounds::all(w));
    }

    /// Computes the cells of `b`.
    fn fill(&mut self, w: &Window, b: Bounds) {
        if b.is_empty() {
            return;
        }
        let res = w.resolution_m;
        let lo = w.cell_centre(b.x0, b.y0);
        let hi = w.cell_centre(b.x1, b.y1);
        let margin = self.half_width2.sqrt() + res;
        // Only the pieces that come within half a width of these cells can make one free.
        let mut near = std::mem::take(&mut self.near);
        let mut row = std::mem::take(&mut self.row);
        near.clear();
        near.extend(self.pieces.iter().filter(|s| !s.misses_box(lo, hi, margin)));
        let o = w.origin();
        let width = w.width as usize;
        for iy in b.y0..=b.y1 {
            // The same arithmetic as `Window::cell_centre`, hoisted out of the row.
            let y = o.y + (f64::from(iy) + 0.5) * res;
            row.clear();
            row.extend(
                near.iter()
                    .filter(|s| !s.misses_box(Point2::new(lo.x, y), Point2::new(hi.x, y), margin)),
            );
            let start = iy as usize * width;
            let cells = &mut self.lethal[start + b.x0 as usize..=start + b.x1 as usize];
            for (ix, cell) in (b.x0..=b.x1).zip(cells) {
                let p = Point2::new(o.x + (f64::from(ix) + 0.5) * res, y);
                *cell = !row.iter().any(|s| s.dist2(p) <= self.half_width2);
            }
        }
        self.near = near;
        self.row = row;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor(pts: &[(f64, f64)], width_m: f64) -> Corridor {
        let v: Vec<Point2> = pts.iter().map(|&(x, y)| Point2::new(x, y)).collect();
        Corridor {
            centre: msgs::FixedVec::from_slice(&v).unwrap(),
            width_m,
        }
    }

    #[test]
    fn distance_with_open_ends() {
        let line = [Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)];
        let d = |x, y| distance_to_centre_line(&line, Point2::new(x, y));
        assert!((d(5.0, 1.5) - 1.5).abs() < 1e-12);
        assert!((d(5.0, -0.7) - 0.7).abs() < 1e-12);
        // Past the ends the line goes on: the lateral offset is all that counts.
        assert!((d(-3.0, 1.0) - 1.0).abs() < 1e-12);
        assert!((d(14.0, -1.0) - 1.0).abs() < 1e-12);
        // A bend: (0,0) → (10,0) → (10,10); the inner corner and the outer round.
        let bend = [
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
        ];
        let d = |x, y| distance_to_centre_line(&bend, Point2::new(x, y));
        assert!((d(9.0, 1.0) - 1.0).abs() < 1e-12);
        // Outer side of the bend: distance to the vertex.
        assert!((d(11.0, -1.0) - 2f64.sqrt()).abs() < 1e-12);
        // Open ends on both sides of the bend.
        assert!((d(-5.0, 0.5) - 0.5).abs() < 1e-12);
        assert!((d(10.5, 30.0) - 0.5).abs() < 1e-12);
        // One point: a disc. Duplicate points are one point. Empty: infinite.
        let one = [Point2::new(1.0, 1.0), Point2::new(1.0, 1.0)];
        assert!((distance_to_centre_line(&one, Point2::new(4.0, 5.0)) - 5.0).abs() < 1e-12);
        assert_eq!(
            distance_to_centre_line(&[], Point2::new(0.0, 0.0)),
            f64::INFINITY
        );
    }

    #[test]
    fn layer_matches_the_distance_rule_after_rolls() {
        let mut w = Window {
            origin_cell: (-100, -100),
            width: 200,
            height: 200,
            resolution_m: 0.05,
        };
        let c = corridor(&[(-20.0, -3.0), (2.0, 1.0), (3.0, 9.0)], 3.0);
        let mut layer = CorridorLayer::new(w.len());
        let mut dirty = Bounds::EMPTY;
        layer.update(&w, (0, 0), Some(&c), &mut dirty);
        assert_eq!(dirty, Bounds::all(&w));
        for (dx, dy) in [(3, 0), (0, -7), (-11, 5), (250, 0), (1, 1)] {
            w.origin_cell.0 += dx;
            w.origin_cell.1 += dy;
            let mut moved = Bounds::EMPTY;
            layer.update(&w, (dx, dy), Some(&c), &mut moved);
            assert_eq!(moved, Bounds::all(&w));
            for iy in 0..w.height {
                for ix in 0..w.width {
                    let p = w.cell_centre(ix, iy);
                    let expected = distance_to_centre_line(&c.centre, p) > 1.5;
                    assert_eq!(
                        layer.lethal()[w.index(ix, iy)],
                        expected,
                        "({ix}, {iy}) after ({dx}, {dy})"
                    );
                }
            }
        }
        // The same corridor again changes nothing; none clears the layer.
        let mut dirty = Bounds::EMPTY;
        layer.update(&w, (0, 0), Some(&c), &mut dirty);
        assert!(dirty.is_empty());
        layer.update(&w, (0, 0), None, &mut dirty);
        assert!(!dirty.is_empty());
        assert!(layer.lethal().iter().all(|&l| !l));
    }
}
