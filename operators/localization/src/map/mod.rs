//! The map of the site: an occupancy grid as Nav2's `map_server` reads and writes it.
//!
//! - [`OccupancyMap`]: the grid, row 0 at the lowest y (like [`msgs::CostGrid`]), cells holding
//!   the `nav_msgs/OccupancyGrid` values ([`FREE`] 0 … [`OCCUPIED`] 100, [`UNKNOWN`] −1);
//! - [`load`] / [`write`]: the YAML + PGM pair of Nav2 ([`yaml`], [`pgm`]);
//! - [`rasterize`] / [`export`]: line segments (walls, box edges) drawn into a map, so that any
//!   simulated world can be saved as a Nav2 map.

use msgs::{Point2, Pose2};

pub mod pgm;
mod raster;
pub mod yaml;

pub use raster::{Bounds, export, rasterize};
pub use yaml::{MapError, MapMode, MapYaml, load, write};

/// A free cell (`nav_msgs/OccupancyGrid`'s 0).
pub const FREE: i8 = 0;
/// An occupied cell (100).
pub const OCCUPIED: i8 = 100;
/// A cell of unknown state (−1).
pub const UNKNOWN: i8 = -1;

/// Cells a map may hold: 2²⁸ (16 384 × 16 384), far beyond any site at 0.05 m (820 m a side),
/// and a guard against a corrupt header asking for gigabytes.
pub const MAX_CELLS: u64 = 1 << 28;

/// A map that cannot be built as asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// The resolution is not a positive finite number.
    #[error("resolution must be finite and > 0 m, got {0}")]
    Resolution(f64),
    /// A side is zero, or the grid holds more than [`MAX_CELLS`].
    #[error("a map must have 1 to {MAX_CELLS} cells, got {width} × {height}")]
    Size {
        /// Cells along x.
        width: u64,
        /// Cells along y.
        height: u64,
    },
    /// The cells given are not `width × height`.
    #[error("{width} × {height} cells expected, {got} given")]
    Cells {
        /// Cells along x.
        width: u32,
        /// Cells along y.
        height: u32,
        /// Cells given.
        got: usize,
    },
    /// The origin is not finite.
    #[error("the origin must be finite, got ({}, {}, {})", .0.x, .0.y, .0.yaw)]
    Origin(Pose2),
    /// The bounds of a rasterisation are empty or not finite.
    #[error("bounds must be finite with min < max, got ({}, {}) to ({}, {})", .min.x, .min.y, .max.x, .max.y)]
    Bounds {
        /// The lower corner.
        min: Point2,
        /// The upper corner.
        max: Point2,
    },
}

/// An occupancy grid in the map frame.
///
/// Cell `(ix, iy)` covers `[ix, ix + 1) × [iy, iy + 1)` resolutions from the origin, along the
/// origin's axes (Nav2's `origin: [x, y, yaw]` is the pose of the lower-left corner of cell
/// `(0, 0)`). Row `iy = 0` is the lowest y, so it is the *last* row of the image.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyMap {
    width: u32,
    height: u32,
    resolution_m: f64,
    origin: Pose2,
    cells: Vec<i8>,
}

impl OccupancyMap {
    /// A `width × height` map with every cell `fill`.
    pub fn new(
        width: u32,
        height: u32,
        resolution_m: f64,
        origin: Pose2,
        fill: i8,
    ) -> Result<Self, GridError> {
        check_shape(width, height, resolution_m, origin)?;
        Ok(Self {
            width,
            height,
            resolution_m,
            origin,
            cells: vec![fill; width as usize * height as usize],
        })
    }

    /// A map of the given cells (row-major, row 0 at the lowest y).
    pub fn from_cells(
        width: u32,
        height: u32,
        resolution_m: f64,
        origin: Pose2,
        cells: Vec<i8>,
    ) -> Result<Self, GridError> {
        check_shape(width, height, resolution_m, origin)?;
        if cells.len() != width as usize * height as usize {
            return Err(GridError::Cells {
                width,
                height,
                got: cells.len(),
            });
        }
        Ok(Self {
            width,
            height,
            resolution_m,
            origin,
            cells,
        })
    }

    /// Cells along the origin's x axis.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Cells along the origin's y axis.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Side of a cell, m.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// Pose of the lower-left corner of cell `(0, 0)` in the map frame.
    pub fn origin(&self) -> Pose2 {
        self.origin
    }

    /// Every cell, row-major, row 0 at the lowest y.
    pub fn cells(&self) -> &[i8] {
        &self.cells
    }

    /// The cell `(ix, iy)`, if inside.
    pub fn get(&self, ix: u32, iy: u32) -> Option<i8> {
        (ix < self.width && iy < self.height)
            .then(|| self.cells[iy as usize * self.width as usize + ix as usize])
    }

    /// Sets the cell `(ix, iy)`; outside, nothing happens.
    pub fn set(&mut self, ix: u32, iy: u32, value: i8) {
        if ix < self.width && iy < self.height {
            self.cells[iy as usize * self.width as usize + ix as usize] = value;
        }
    }

    /// Whether a cell value counts as an obstacle for matching: exactly [`OCCUPIED`], as AMCL's
    /// likelihood field takes it (a `scale` map's intermediate values are neither free nor
    /// obstacle).
    pub fn is_occupied(value: i8) -> bool {
        value == OCCUPIED
    }

    /// `p` (map frame) in the grid's own frame, m: from the origin along its axes.
    pub fn to_grid(&self, p: Point2) -> Point2 {
        let (s, c) = self.origin.yaw.sin_cos();
        let (dx, dy) = (p.x - self.origin.x, p.y - self.origin.y);
        Point2::new(c * dx + s * dy, -s * dx + c * dy)
    }

    /// The cell holding `p` (map frame), if inside.
    pub fn cell_of(&self, p: Point2) -> Option<(u32, u32)> {
        let g = self.to_grid(p);
        let (fx, fy) = (
            (g.x / self.resolution_m).floor(),
            (g.y / self.resolution_m).floor(),
        );
        (fx >= 0.0 && fy >= 0.0 && fx < f64::from(self.width) && fy < f64::from(self.height))
            .then_some((fx as u32, fy as u32))
    }

    /// The centre of cell `(ix, iy)` in the map frame.
    pub fn cell_centre(&self, ix: u32, iy: u32) -> Point2 {
        let r = self.resolution_m;
        self.origin.transform(Point2::new(
            (f64::from(ix) + 0.5) * r,
            (f64::from(iy) + 0.5) * r,
        ))
    }
}

fn check_shape(width: u32, height: u32, resolution_m: f64, origin: Pose2) -> Result<(), GridError> {
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return Err(GridError::Resolution(resolution_m));
    }
    let n = u64::from(width) * u64::from(height);
    if n == 0 || n > MAX_CELLS {
        return Err(GridError::Size {
            width: width.into(),
            height: height.into(),
        });
    }
    if !(origin.x.is_finite() && origin.y.is_finite() && origin.yaw.is_finite()) {
        return Err(GridError::Origin(origin));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_placed_along_the_origins_axes() {
        let mut m = OccupancyMap::new(4, 3, 0.5, Pose2::new(1.0, 2.0, 0.0), FREE).unwrap();
        m.set(3, 2, OCCUPIED);
        assert_eq!(m.get(3, 2), Some(OCCUPIED));
        assert_eq!(m.get(4, 2), None);
        assert_eq!(m.cells()[2 * 4 + 3], OCCUPIED);
        assert_eq!(m.cell_of(Point2::new(2.74, 3.49)), Some((3, 2)));
        assert_eq!(m.cell_of(Point2::new(0.99, 2.0)), None);
        let c = m.cell_centre(0, 0);
        assert!((c.x - 1.25).abs() < 1e-12 && (c.y - 2.25).abs() < 1e-12);
        // A map turned a quarter left: its x axis is the map's +y.
        let m = OccupancyMap::new(
            4,
            3,
            0.5,
            Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
            0,
        )
        .unwrap();
        assert_eq!(m.cell_of(Point2::new(0.9, 3.6)), Some((3, 0)));
        let c = m.cell_centre(3, 0);
        assert!(
            (c.x - 0.75).abs() < 1e-12 && (c.y - 3.75).abs() < 1e-12,
            "{c:?}"
        );
    }

    #[test]
    fn bad_shapes_are_refused() {
        let o = Pose2::default();
        assert_eq!(
            OccupancyMap::new(2, 2, 0.0, o, 0),
            Err(GridError::Resolution(0.0))
        );
        assert!(matches!(
            OccupancyMap::new(0, 2, 0.1, o, 0),
            Err(GridError::Size { .. })
        ));
        assert!(matches!(
            OccupancyMap::from_cells(2, 2, 0.1, o, vec![0; 3]),
            Err(GridError::Cells { got: 3, .. })
        ));
        assert!(matches!(
            OccupancyMap::new(2, 2, 0.1, Pose2::new(f64::NAN, 0.0, 0.0), 0),
            Err(GridError::Origin(_))
        ));
    }
}
