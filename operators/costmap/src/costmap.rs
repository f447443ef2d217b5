//! The rolling costmap: the three layers and the master grid.

use msgs::{Corridor, CostGrid, Header, ObstaclePoints, Point2, Pose2, cost};

use crate::edt::{DistanceTransform, NO_SITE};
use crate::grid::{Bounds, Window};
use crate::inflation::CostTable;
use crate::{CostmapParams, ParamsError, corridor::CorridorLayer, obstacle::ObstacleLayer};

/// What one [`Costmap::update`] takes. Every point is in the grid's world frame (the map frame).
#[derive(Debug, Clone, Copy)]
pub struct UpdateInput<'a> {
    /// Copied into the published grid (the stamp of the scan, the frame of the points).
    pub header: Header,
    /// The robot's pose: the window centres on its position (the heading is not used; the window
    /// stays axis-aligned).
    pub robot: Pose2,
    /// Where the beams start: the lidar's position when the scan was taken.
    pub sensor: Point2,
    /// Beam endpoints that hit something: marked lethal (within `mark_range_m`).
    pub hits: &'a [Point2],
    /// Endpoints of beams that saw nothing: free up to there.
    pub free: &'a [Point2],
    /// The corridor to stay in, or `None` for no virtual walls (an empty centre line is `None`
    /// too).
    pub corridor: Option<&'a Corridor>,
    /// Whether the forks carry a load: selects `r_loaded_m` rather than `r_unloaded_m`.
    pub loaded: bool,
}

impl<'a> UpdateInput<'a> {
    /// The input for one [`ObstaclePoints`] message from the lidar operator.
    pub fn from_points(
        points: &'a ObstaclePoints,
        robot: Pose2,
        corridor: Option<&'a Corridor>,
        loaded: bool,
    ) -> Self {
        Self {
            header: points.header,
            robot,
            sensor: points.sensor,
            hits: &points.hits,
            free: &points.free,
            corridor,
            loaded,
        }
    }

    fn check(&self) -> Result<(), InputError> {
        let p = self.robot;
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(InputError::NonFinitePose(p));
        }
        if !(self.sensor.x.is_finite() && self.sensor.y.is_finite()) {
            return Err(InputError::NonFiniteSensor(self.sensor));
        }
        if let Some(c) = self.corridor.filter(|c| !c.centre.is_empty()) {
            if !(c.width_m.is_finite() && c.width_m > 0.0) {
                return Err(InputError::CorridorWidth(c.width_m));
            }
            if let Some((index, &point)) = c
                .centre
                .iter()
                .enumerate()
                .find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
            {
                return Err(InputError::CorridorPoint { index, point });
            }
        }
        Ok(())
    }
}

/// An [`UpdateInput`] that cannot be used; the costmap is left as it was.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InputError {
    /// The robot's position is not finite.
    #[error("robot pose ({}, {}) is not finite", .0.x, .0.y)]
    NonFinitePose(Pose2),
    /// The sensor's position is not finite.
    #[error("sensor position ({}, {}) is not finite", .0.x, .0.y)]
    NonFiniteSensor(Point2),
    /// The corridor's width is not a finite number above 0.
    #[error("corridor width must be a finite number of metres above 0, got {0}")]
    CorridorWidth(f64),
    /// A point of the corridor's centre line is not finite.
    #[error("corridor centre point {index} ({}, {}) is not finite", .point.x, .point.y)]
    CorridorPoint {
        /// Its index in the centre line.
        index: usize,
        /// The point.
        point: Point2,
    },
}

/// What one [`Costmap::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UpdateStats {
    /// How far the window's origin moved, in cells (x, y).
    pub shift_cells: (i64, i64),
    /// Hits marked lethal.
    pub hits_marked: u32,
    /// Hits not marked: beyond `mark_range_m`, or outside the window (they still cleared their
    /// beam).
    pub hits_not_marked: u32,
    /// Hits and free endpoints skipped because they were not finite.
    pub points_rejected: u32,
    /// Whether the lethal cells changed, so the distance transform ran.
    pub distances_recomputed: bool,
}

/// The rolling local costmap (see the [crate docs](crate)).
///
/// Build it once with [`Costmap::new`], call [`Costmap::update`] once per scan, and publish
/// [`Costmap::grid`] (or copy it into a message with [`Costmap::write_grid`]).
#[derive(Debug, Clone)]
pub struct Costmap {
    params: CostmapParams,
    window: Window,
    obstacles: ObstacleLayer,
    corridor: CorridorLayer,
    /// Master lethal mask: lethal in either layer.
    lethal: Vec<bool>,
    /// Squared distance in cells² from each cell centre to the nearest lethal cell centre.
    dist2: Vec<u32>,
    edt: DistanceTransform,
    /// Eq. (1) tables: unloaded, loaded.
    tables: [CostTable; 2],
    loaded: bool,
    grid: Box<CostGrid>,
}

impl Costmap {
    /// A costmap with no obstacle seen yet and no corridor, centred on the world origin until the
    /// first update. Refuses invalid parameters ([`CostmapParams::validate`]).
    pub fn new(params: CostmapParams) -> Result<Self, ParamsError> {
        params.validate()?;
        let n = params.cells_per_side();
        let mut window = Window {
            origin_cell: (0, 0),
            width: n,
            height: n,
            resolution_m: params.resolution_m,
        };
        window.origin_cell = window.origin_cell_centred_on(Point2::new(0.0, 0.0));
        let cells = window.len();
        let max_d2 = 2 * u64::from(n.saturating_sub(1)).pow(2);
        let table = |loaded| CostTable::new(&params.inflation(loaded), params.resolution_m, max_d2);
        let mut grid = msgs::zeroed_box::<CostGrid>();
        grid.width = n;
        grid.height = n;
        grid.resolution_m = params.resolution_m;
        grid.origin = window.origin();
        grid.cells
            .resize(cells, cost::FREE)
            .map_err(|_| ParamsError::TooManyCells {
                cells_per_side: f64::from(n),
                max: msgs::MAX_GRID_CELLS,
            })?;
        let mut map = Self {
            params,
            window,
            obstacles: ObstacleLayer::new(cells),
            corridor: CorridorLayer::new(cells),
            lethal: vec![false; cells],
            dist2: vec![NO_SITE; cells],
            edt: DistanceTransform::new(n as usize, n as usize),
            tables: [table(false), table(true)],
            loaded: false,
            grid,
        };
        map.write_costs();
        Ok(map)
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &CostmapParams {
        &self.params
    }

    /// The inflation radius in use (of the last update's load state), m.
    pub fn radius_m(&self) -> f64 {
        self.params.radius_m(self.loaded)
    }

    /// Runs one update: rolls the window to `input.robot`, updates the obstacle layer with the
    /// scan and the corridor layer with the corridor, and recomputes the inflation (eq. 1) where
    /// needed, so that [`Costmap::grid`] holds the result. A bad input is refused and changes
    /// nothing.
    pub fn update(&mut self, input: &UpdateInput<'_>) -> Result<UpdateStats, InputError> {
        input.check()?;
        let mut stats = UpdateStats::default();
        // Pass 1: each layer grows the dirty bounds.
        let mut dirty = Bounds::EMPTY;
        let target = self.window.origin_cell_centred_on(input.robot.position());
        let (dx, dy) = (
            target.0.saturating_sub(self.window.origin_cell.0),
            target.1.saturating_sub(self.window.origin_cell.1),
        );
        if (dx, dy) != (0, 0) {
            self.window.origin_cell = target;
            self.obstacles.roll(&self.window, dx, dy);
            dirty = Bounds::all(&self.window);
            stats.shift_cells = (dx, dy);
        }
        self.corridor
            .update(&self.window, (dx, dy), input.corridor, &mut dirty);
        let counts = self
            .obstacles
            .update(&self.window, input, &self.params, &mut dirty);
        stats.hits_marked = counts.marked;
        stats.hits_not_marked = counts.not_marked;
        stats.points_rejected = counts.rejected;
        // Pass 2: the master lethal mask in the dirty window, then the inflation.
        // The distances depend on the mask only. A cell in the bounds may have flipped and flipped
        // back (a beam cleared a cell that a hit of the same scan marked again), and a roll along
        // a straight corridor may leave the mask as it was: the transform runs only if the mask
        // really changed.
        let mut changed = false;
        if !dirty.is_empty() {
            let (obstacles, corridor) = (self.obstacles.cells(), self.corridor.lethal());
            let w = self.window.width as usize;
            for iy in dirty.y0 as usize..=dirty.y1 as usize {
                let row = iy * w + dirty.x0 as usize..=iy * w + dirty.x1 as usize;
                for ((m, &o), &c) in self.lethal[row.clone()]
                    .iter_mut()
                    .zip(&obstacles[row.clone()])
                    .zip(&corridor[row])
                {
                    let l = o == cost::LETHAL || c;
                    changed |= l != *m;
                    *m = l;
                }
            }
        }
        if changed {
            // Eq. (1) reaches r + ln(cost_max − 1)/factor (≈ 5.9 m by default), more than half the
            // window: any change can move costs anywhere, so the distances are recomputed whole
            // (in linear time) rather than in a window.
            self.edt.compute(&self.lethal, &mut self.dist2);
            stats.distances_recomputed = true;
        }
        self.loaded = input.loaded;
        self.write_costs();
        self.grid.header = input.header;
        self.grid.origin = self.window.origin();
        Ok(stats)
    }

    /// Writes the master grid from the distances, the load state and (with `track_unknown`) the
    /// obstacle layer's unknown cells.
    fn write_costs(&mut self) {
        let table = &self.tables[usize::from(self.loaded)];
        self.grid.inflation = self.params.inflation(self.loaded);
        let out = &mut self.grid.cells[..];
        if self.params.track_unknown {
            let obstacles = self.obstacles.cells();
            for ((c, &d2), &o) in out.iter_mut().zip(&self.dist2).zip(obstacles) {
                let v = table.cost(d2);
                *c = if o == cost::UNKNOWN && v < cost::INSCRIBED {
                    cost::UNKNOWN
                } else {
                    v
                };
            }
        } else {
            for (c, &d2) in out.iter_mut().zip(&self.dist2) {
                *c = table.cost(d2);
            }
        }
    }

    /// The master grid of the last update: `width × height` costs ([`msgs::cost`]), its origin
    /// a whole number of cells, its header the last input's.
    pub fn grid(&self) -> &CostGrid {
        &self.grid
    }

    /// Copies the master grid into `out` (for example a message being published in place). Only
    /// the used cells are copied.
    pub fn write_grid(&self, out: &mut CostGrid) {
        out.header = self.grid.header;
        out.origin = self.grid.origin;
        out.resolution_m = self.grid.resolution_m;
        out.width = self.grid.width;
        out.height = self.grid.height;
        out.inflation = self.grid.inflation;
        out.cells.clear();
        // Cannot fail: `out.cells` was just emptied and has the capacity `self.grid.cells` has.
        let _ = out.cells.extend_from_slice(&self.grid.cells);
    }

    /// Distance, m, from the centre of cell `(ix, iy)` to the nearest lethal cell centre (of the
    /// obstacle or corridor layer): 0 on a lethal cell, infinite if the window holds none, `None`
    /// outside the grid. The inflation costs are eq. (1) of this distance.
    pub fn distance_m(&self, ix: u32, iy: u32) -> Option<f64> {
        if ix >= self.window.width || iy >= self.window.height {
            return None;
        }
        let d2 = self.dist2[self.window.index(ix, iy)];
        Some(if d2 == NO_SITE {
            f64::INFINITY
        } else {
            f64::from(d2).sqrt() * self.window.resolution_m
        })
    }

    /// [`Costmap::distance_m`] of the cell holding world point `p`.
    pub fn distance_at_m(&self, p: Point2) -> Option<f64> {
        self.window
            .cell_of(p)
            .and_then(|(ix, iy)| self.distance_m(ix, iy))
    }

    /// The whole distance field, row-major like the grid: squared distances in cells², to be
    /// multiplied by `resolution_m²`; [`NO_SITE`] where there is no lethal cell.
    pub fn squared_distances_cells(&self) -> &[u32] {
        &self.dist2
    }

    /// Forgets every obstacle seen (the corridor stays) and recomputes the grid.
    pub fn clear_obstacles(&mut self) {
        self.obstacles.reset();
        self.lethal.copy_from_slice(self.corridor.lethal());
        self.edt.compute(&self.lethal, &mut self.dist2);
        self.write_costs();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{distance_to_centre_line, edt::squared_edt};
    use rand::{RngExt, SeedableRng};

    /// What a from-scratch recompute gives for the current layers: the costs, by brute force when
    /// `brute` (small grids), else by a fresh transform.
    fn reference(map: &Costmap, brute: bool) -> Vec<u8> {
        let w = map.window;
        let obstacles = map.obstacles.cells();
        let corridor = map.corridor.lethal();
        let lethal: Vec<bool> = (0..w.len())
            .map(|i| obstacles[i] == cost::LETHAL || corridor[i])
            .collect();
        let d2: Vec<u32> = if brute {
            let sites: Vec<usize> = (0..w.len()).filter(|&i| lethal[i]).collect();
            let wi = w.width as usize;
            (0..w.len())
                .map(|i| {
                    sites
                        .iter()
                        .map(|&s| {
                            let (dx, dy) = (
                                (i % wi).abs_diff(s % wi) as u32,
                                (i / wi).abs_diff(s / wi) as u32,
                            );
                            dx * dx + dy * dy
                        })
                        .min()
                        .unwrap_or(NO_SITE)
                })
                .collect()
        } else {
            squared_edt(&lethal, w.width as usize, w.height as usize)
        };
        let p = map.params;
        (0..w.len())
            .map(|i| {
                let d = if d2[i] == NO_SITE {
                    f64::INFINITY
                } else {
                    f64::from(d2[i]).sqrt() * p.resolution_m
                };
                let c = p.inflation(map.loaded).cost_at(d);
                if p.track_unknown && obstacles[i] == cost::UNKNOWN && c < cost::INSCRIBED {
                    cost::UNKNOWN
                } else {
                    c
                }
            })
            .collect()
    }

    fn check_corridor(map: &Costmap, c: Option<&Corridor>) {
        let w = map.window;
        for iy in 0..w.height {
            for ix in 0..w.width {
                let expected = c.is_some_and(|c| {
                    distance_to_centre_line(&c.centre, w.cell_centre(ix, iy)) > 0.5 * c.width_m
                });
                assert_eq!(
                    map.corridor.lethal()[w.index(ix, iy)],
                    expected,
                    "corridor cell ({ix}, {iy})"
                );
            }
        }
    }

    fn corridor(pts: &[(f64, f64)], width_m: f64) -> Corridor {
        let v: Vec<Point2> = pts.iter().map(|&(x, y)| Point2::new(x, y)).collect();
        Corridor {
            centre: msgs::FixedVec::from_slice(&v).unwrap(),
            width_m,
        }
    }

    /// Random sequences of updates (moves, scans, corridors on and off, load switches): the grid
    /// kept up to date incrementally equals a from-scratch recompute after every step.
    #[test]
    fn incremental_equals_full_recompute() {
        let corridors = [
            corridor(&[(-10.0, -0.3), (10.0, 0.4)], 1.6),
            corridor(&[(-3.0, 2.0), (0.0, 0.0), (0.5, -4.0)], 1.0),
        ];
        for (seed, track_unknown, small) in [
            (1, false, true),
            (2, true, true),
            (3, false, false),
            (4, true, false),
        ] {
            let params = if small {
                CostmapParams {
                    size_m: 3.0,
                    resolution_m: 0.1,
                    factor: 3.0,
                    track_unknown,
                    ..CostmapParams::DEFAULT
                }
            } else {
                CostmapParams {
                    track_unknown,
                    ..CostmapParams::DEFAULT
                }
            };
            let mut map = Costmap::new(params).unwrap();
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let mut robot = Point2::new(0.0, 0.0);
            let half = params.size_m / 2.0;
            for step in 0..40 {
                if rng.random_bool(0.6) {
                    robot.x += rng.random_range(-0.4..0.4) * half;
                    robot.y += rng.random_range(-0.4..0.4) * half;
                }
                let n = rng.random_range(0..60);
                let mut pts = |k: usize| -> Vec<Point2> {
                    (0..k)
                        .map(|_| {
                            Point2::new(
                                robot.x + rng.random_range(-1.3..1.3) * half,
                                robot.y + rng.random_range(-1.3..1.3) * half,
                            )
                        })
                        .collect()
                };
                let hits = pts(n);
                let free = pts(n / 3);
                let c = match rng.random_range(0..3) {
                    0 => None,
                    k => Some(&corridors[k - 1]),
                };
                let input = UpdateInput {
                    header: Header::default(),
                    robot: Pose2::new(robot.x, robot.y, 0.0),
                    sensor: Point2::new(robot.x + 0.1, robot.y),
                    hits: &hits,
                    free: &free,
                    corridor: c,
                    loaded: rng.random_bool(0.5),
                };
                map.update(&input).unwrap();
                assert_eq!(
                    &map.grid().cells[..],
                    &reference(&map, small)[..],
                    "seed {seed} step {step}"
                );
                check_corridor(&map, c);
                // The published origin is the window's, a whole number of cells.
                let o = map.grid().origin;
                assert!(
                    (o.x / params.resolution_m - (o.x / params.resolution_m).round()).abs() < 1e-6
                );
            }
            map.clear_obstacles();
            assert_eq!(&map.grid().cells[..], &reference(&map, small)[..]);
            assert!(map.obstacles.cells().iter().all(|&c| c == cost::UNKNOWN));
        }
    }
}
