//! The obstacle layer: lidar hits marked lethal, free space cleared along the beams.
//!
//! Like costmap_2d's `ObstacleLayer`, each scan first clears every beam (from the sensor to the
//! hit, the hit's cell excluded; from the sensor to a free endpoint, the endpoint's cell included),
//! then marks the hits, so that a beam grazing a wall does not erase the wall seen by its
//! neighbours. A cell keeps its state until a beam changes it or the window rolls past it: there
//! is no time decay (this crate has no clock), an obstacle that moved disappears when a beam sees
//! through its old place.

use msgs::{Point2, cost};

use crate::grid::{Bounds, Window};
use crate::{CostmapParams, UpdateInput};
use forklift::raytrace::IndexWalk;

/// Obstacle cells: [`cost::FREE`] (seen free), [`cost::LETHAL`] (hit), [`cost::UNKNOWN`] (never
/// seen, or rolled in).
#[derive(Debug, Clone)]
pub(crate) struct ObstacleLayer {
    cells: Vec<u8>,
    /// One scan's beams to clear, each with how many of its cells it frees (all, or all but its
    /// last where that is its hit's cell, [`clear`]), and the cells to mark (each finite hit's
    /// within the marking range and the window): kept between scans so that a scan allocates
    /// nothing.
    beams: Vec<(IndexWalk, u64)>,
    marks: Vec<(u32, u32)>,
}

/// What one scan did to the layer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct ScanCounts {
    pub marked: u32,
    pub not_marked: u32,
    pub rejected: u32,
}

impl ObstacleLayer {
    pub fn new(cells: usize) -> Self {
        Self {
            cells: vec![cost::UNKNOWN; cells],
            beams: Vec::new(),
            marks: Vec::new(),
        }
    }

    pub fn cells(&self) -> &[u8] {
        &self.cells
    }

    pub fn roll(&mut self, w: &Window, dx: i64, dy: i64) {
        crate::grid::shift(&mut self.cells, w.width, w.height, dx, dy, cost::UNKNOWN);
    }

    pub fn reset(&mut self) {
        self.cells.fill(cost::UNKNOWN);
    }

    /// Clears along the beams from the sensor to each of the hits and free endpoints, then marks
    /// the hits within `mark_range_m`. Clearing stops `clear_range_m` from the sensor. Grows
    /// `dirty` by (at least) every cell that became or stopped being lethal. Non-finite points
    /// are skipped.
    pub fn update(
        &mut self,
        w: &Window,
        scan: &UpdateInput<'_>,
        params: &CostmapParams,
        dirty: &mut Bounds,
    ) -> ScanCounts {
        let (sensor, hits, free) = (scan.sensor, scan.hits, scan.free);
        let (mark_range_m, clear_range_m) = (params.mark_range_m, params.clear_range_m);
        let mut counts = ScanCounts::default();
        let s = w.in_cells(sensor);
        let clear_cells = clear_range_m / w.resolution_m;
        let finite = |p: &Point2| p.x.is_finite() && p.y.is_finite();
        let mark2 = mark_range_m * mark_range_m;
        self.beams.clear();
        self.marks.clear();
        for (p, is_hit) in hits
            .iter()
            .map(|p| (p, true))
            .chain(free.iter().map(|p| (p, false)))
        {
            if !finite(p) {
                counts.rejected += 1;
                continue;
            }
            let e = w.in_cells(*p);
            // A hit's own cell: left as it is by its beam, marked if within range.
            let cell = if is_hit { w.cell_at(e) } else { None };
            if is_hit {
                let (dx, dy) = (p.x - sensor.x, p.y - sensor.y);
                match cell.filter(|_| dx * dx + dy * dy <= mark2) {
                    Some(c) => self.marks.push(c),
                    None => counts.not_marked += 1,
                }
            }
            if let Some(walk) = beam(w, s, e, clear_cells) {
                let ((x0, y0), (x1, y1)) = (walk.first_cell(), walk.last_cell());
                dirty.add(x0, y0);
                dirty.add(x1, y1);
                let keeps_last = cell.is_some_and(|(x, y)| w.index(x, y) == walk.last());
                self.beams
                    .push((walk, walk.steps() + u64::from(!keeps_last)));
            }
        }
        clear(&mut self.cells, &mut self.beams);
        for &(ix, iy) in &self.marks {
            let c = &mut self.cells[w.index(ix, iy)];
            if *c != cost::LETHAL {
                *c = cost::LETHAL;
                dirty.add(ix, iy);
            }
            counts.marked += 1;
        }
        counts
    }
}

/// The walk of a beam from `s` towards `e` (cell units), at most `max_cells` long, inside the
/// window; `None` if it misses the window.
fn beam(w: &Window, s: (f64, f64), e: (f64, f64), max_cells: f64) -> Option<IndexWalk> {
    let (dx, dy) = (e.0 - s.0, e.1 - s.1);
    let len = (dx * dx + dy * dy).sqrt();
    let e = if len > max_cells {
        let k = max_cells / len;
        (s.0 + k * dx, s.1 + k * dy)
    } else {
        e
    };
    IndexWalk::new(s, e, w.width, w.height)
}

/// Frees every cell of every beam but the one each must leave as it is. A walk visits no cell
/// twice, so what a beam leaves is the same whatever order the beams run in: the union of their
/// cells, less each one's own skipped cell, is freed. The beams are walked two at a time, their
/// steps interleaved, so that the two chains of dependent operations overlap.
///
/// A beam's skipped cell, its hit's, can only be the last of its walk: the walk ends in the cell
/// of its end point, which is the hit's unless the beam was shortened to the clearing range, and
/// then the hit lies beyond the end point along the beam, so its cell is either the end point's
/// or one the walk never reaches (it moves towards the end cell in x and in y and stops there).
/// So each walk writes its cells but, where the skipped cell is its last, that one: `beams`
/// holds each walk with how many of its cells it writes (its first, then that many less one of
/// its steps).
fn clear(cells: &mut [u8], beams: &mut [(IndexWalk, u64)]) {
    let mut free = |i: usize| {
        if let Some(c) = cells.get_mut(i) {
            *c = cost::FREE;
        }
    };
    let mut pairs = beams.chunks_exact_mut(2);
    for pair in &mut pairs {
        let [(a, na), (b, nb)] = pair else {
            continue;
        };
        let (na, nb) = (*na, *nb);
        if na > 0 {
            free(a.first());
        }
        if nb > 0 {
            free(b.first());
        }
        let (ra, rb) = (na.saturating_sub(1), nb.saturating_sub(1));
        let both = ra.min(rb);
        for _ in 0..both {
            free(a.step());
            free(b.step());
        }
        for _ in both..ra {
            free(a.step());
        }
        for _ in both..rb {
            free(b.step());
        }
    }
    for (walk, n) in pairs.into_remainder() {
        let n = *n;
        if n > 0 {
            free(walk.first());
        }
        for _ in 1..n {
            free(walk.step());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use forklift::raytrace::for_each_cell_index;
    use msgs::Header;
    use rand::{RngExt, SeedableRng};

    /// Clearing beam by beam, each saving its hit's cell before its walk and putting it back
    /// after: what the interleaved walks must leave, cell for cell.
    fn reference(
        cells: &mut [u8],
        w: &Window,
        input: &UpdateInput<'_>,
        params: &CostmapParams,
    ) -> Bounds {
        let mut dirty = Bounds::EMPTY;
        let s = w.in_cells(input.sensor);
        let max_cells = params.clear_range_m / w.resolution_m;
        let beams = input.hits.iter().map(|p| (p, true));
        for (p, is_hit) in beams.chain(input.free.iter().map(|p| (p, false))) {
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            let e = w.in_cells(*p);
            let (dx, dy) = (e.0 - s.0, e.1 - s.1);
            let len = (dx * dx + dy * dy).sqrt();
            let e = if len > max_cells {
                (s.0 + max_cells / len * dx, s.1 + max_cells / len * dy)
            } else {
                e
            };
            let skip = is_hit
                .then(|| w.cell_of(*p).map(|(x, y)| w.index(x, y)))
                .flatten();
            let saved = skip.map(|i| (i, cells[i]));
            let ends = for_each_cell_index(s, e, w.width, w.height, |i| cells[i] = cost::FREE);
            if let Some((first, last)) = ends {
                let width = w.width as usize;
                dirty.add((first % width) as u32, (first / width) as u32);
                dirty.add((last % width) as u32, (last / width) as u32);
            }
            if let Some((i, c)) = saved {
                cells[i] = c;
            }
        }
        dirty
    }

    /// Random windows and scans (hits sharing cells, beams through other beams' hits, beams
    /// shortened by the clearing range, points outside the window and not finite), on a layer
    /// already holding hits and unknown cells: the same cells, marks and dirty bounds as beam by
    /// beam.
    #[test]
    fn interleaved_beams_clear_what_one_beam_at_a_time_does() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        for case in 0..1500 {
            let n = rng.random_range(4..40);
            let w = Window {
                origin_cell: (rng.random_range(-50..50), rng.random_range(-50..50)),
                width: n,
                height: rng.random_range(4..40),
                resolution_m: 0.1,
            };
            let params = CostmapParams {
                clear_range_m: rng.random_range(0.5..3.0),
                mark_range_m: rng.random_range(0.5..3.0),
                ..CostmapParams::DEFAULT
            };
            let o = w.origin();
            let (sx, sy) = (f64::from(w.width) * 0.1, f64::from(w.height) * 0.1);
            // Some points on cell edges and corners (where a walk's end cell and a point's cell
            // are decided by a floor each).
            let point = |rng: &mut rand_pcg::Pcg64, margin: f64| {
                let mut v = |size: f64| {
                    let v = rng.random_range(-margin..size + margin);
                    if rng.random_bool(0.3) {
                        (v / 0.1).round() * 0.1
                    } else {
                        v
                    }
                };
                let (x, y) = (v(sx), v(sy));
                Point2::new(o.x + x, o.y + y)
            };
            let sensor = point(&mut rng, 0.0);
            let count = rng.random_range(0..80);
            let mut hits: Vec<Point2> = (0..count).map(|_| point(&mut rng, 1.0)).collect();
            // Two hits in one cell, a hit on another beam's way, and one just beyond the
            // clearing range (its beam shortened to end in or next to its cell).
            if hits.len() > 2 {
                hits[1] = Point2::new(hits[0].x + 0.01, hits[0].y - 0.01);
                let (a, b) = (sensor, hits[2]);
                hits.push(Point2::new(0.5 * (a.x + b.x), 0.5 * (a.y + b.y)));
                let (dx, dy) = (b.x - a.x, b.y - a.y);
                let k = (params.clear_range_m + rng.random_range(0.0..0.1)) / dx.hypot(dy);
                hits.push(Point2::new(a.x + k * dx, a.y + k * dy));
            }
            if case % 7 == 0 {
                hits.push(Point2::new(f64::NAN, 0.0));
            }
            let count = rng.random_range(0..30);
            let free: Vec<Point2> = (0..count).map(|_| point(&mut rng, 2.0)).collect();
            let mut layer = ObstacleLayer::new(w.len());
            for c in layer.cells.iter_mut() {
                *c = [cost::UNKNOWN, cost::LETHAL, cost::FREE][rng.random_range(0..3)];
            }
            let mut want = layer.cells.clone();
            let input = UpdateInput {
                header: Header::default(),
                robot: msgs::Pose2::new(sensor.x, sensor.y, 0.0),
                sensor,
                hits: &hits,
                free: &free,
                corridor: None,
                loaded: false,
            };
            let mut want_dirty = reference(&mut want, &w, &input, &params);
            let mut dirty = Bounds::EMPTY;
            layer.update(&w, &input, &params, &mut dirty);
            // The reference clears only; marking is the same code for both.
            let mark2 = params.mark_range_m * params.mark_range_m;
            for p in hits.iter().filter(|p| p.x.is_finite()) {
                let (dx, dy) = (p.x - sensor.x, p.y - sensor.y);
                if dx * dx + dy * dy <= mark2
                    && let Some((ix, iy)) = w.cell_of(*p)
                {
                    if want[w.index(ix, iy)] != cost::LETHAL {
                        want_dirty.add(ix, iy);
                    }
                    want[w.index(ix, iy)] = cost::LETHAL;
                }
            }
            assert_eq!(layer.cells, want, "case {case}");
            if !want_dirty.is_empty() {
                assert_eq!(
                    (dirty.x0, dirty.y0, dirty.x1, dirty.y1),
                    (want_dirty.x0, want_dirty.y0, want_dirty.x1, want_dirty.y1),
                    "case {case}"
                );
            }
        }
    }
}
