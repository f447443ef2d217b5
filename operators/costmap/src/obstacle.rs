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
use forklift::raytrace::for_each_cell_index;

/// Obstacle cells: [`cost::FREE`] (seen free), [`cost::LETHAL`] (hit), [`cost::UNKNOWN`] (never
/// seen, or rolled in).
#[derive(Debug, Clone)]
pub(crate) struct ObstacleLayer {
    cells: Vec<u8>,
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
            let skip = if is_hit {
                w.cell_of(*p).map(|(x, y)| w.index(x, y))
            } else {
                None
            };
            self.clear(w, s, e, clear_cells, skip, dirty);
        }
        let mark2 = mark_range_m * mark_range_m;
        for p in hits.iter().filter(|p| finite(p)) {
            let (dx, dy) = (p.x - sensor.x, p.y - sensor.y);
            let cell = (dx * dx + dy * dy <= mark2)
                .then(|| w.cell_of(*p))
                .flatten();
            let Some((ix, iy)) = cell else {
                counts.not_marked += 1;
                continue;
            };
            let c = &mut self.cells[w.index(ix, iy)];
            if *c != cost::LETHAL {
                *c = cost::LETHAL;
                dirty.add(ix, iy);
            }
            counts.marked += 1;
        }
        counts
    }

    /// Frees the cells from `s` towards `e` (cell units), at most `max_cells` long, except `skip`,
    /// and grows `dirty` by the beam's bounding box (every cell it may have freed).
    fn clear(
        &mut self,
        w: &Window,
        s: (f64, f64),
        e: (f64, f64),
        max_cells: f64,
        skip: Option<usize>,
        dirty: &mut Bounds,
    ) {
        let (dx, dy) = (e.0 - s.0, e.1 - s.1);
        let len = (dx * dx + dy * dy).sqrt();
        let e = if len > max_cells {
            let k = max_cells / len;
            (s.0 + k * dx, s.1 + k * dy)
        } else {
            e
        };
        // The inner loop only stores: the skipped cell is put back afterwards, and the dirty
        // bounds take the whole beam (the mask comparison downstream finds what really changed).
        let saved = skip.and_then(|i| self.cells.get(i).copied().map(|c| (i, c)));
        let cells = &mut self.cells;
        let ends = for_each_cell_index(s, e, w.width, w.height, |i| {
            if let Some(c) = cells.get_mut(i) {
                *c = cost::FREE;
            }
        });
        if let Some((first, last)) = ends {
            let width = w.width as usize;
            dirty.add((first % width) as u32, (first / width) as u32);
            dirty.add((last % width) as u32, (last / width) as u32);
        }
        if let Some((i, c)) = saved {
            self.cells[i] = c;
        }
    }
}
