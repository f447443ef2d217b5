//! Line segments (walls, box edges) drawn into an occupancy map, and saved as a Nav2 map.

use std::path::Path;

use forklift::raytrace::CellWalk;
use msgs::{Point2, Pose2};

use super::yaml::{MapError, write};
use super::{FREE, GridError, OCCUPIED, OccupancyMap};

/// An axis-aligned box in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The lower-left corner.
    pub min: Point2,
    /// The upper-right corner.
    pub max: Point2,
}

impl Bounds {
    /// The smallest box holding every end of `segments`, grown by `margin_m` on each side
    /// (`None` without segments or with a non-finite end).
    pub fn around(segments: &[(Point2, Point2)], margin_m: f64) -> Option<Bounds> {
        let mut it = segments.iter().flat_map(|(a, b)| [*a, *b]);
        let first = it.next()?;
        let (mut min, mut max) = (first, first);
        for p in it {
            min = Point2::new(min.x.min(p.x), min.y.min(p.y));
            max = Point2::new(max.x.max(p.x), max.y.max(p.y));
        }
        let b = Bounds {
            min: Point2::new(min.x - margin_m, min.y - margin_m),
            max: Point2::new(max.x + margin_m, max.y + margin_m),
        };
        [b.min.x, b.min.y, b.max.x, b.max.y]
            .iter()
            .all(|v| v.is_finite())
            .then_some(b)
    }

    /// These bounds with `min` moved down (by less than one and a half cells) so that the cells
    /// of a map at `resolution_m` from there have their centres on multiples of the resolution.
    /// A wall on a round coordinate then runs through its cells' centres; on a cell boundary it
    /// would be drawn in the cells on one side of it, half a cell off — a bias every scan
    /// matched to the map inherits (0.025 m at 0.05 m cells).
    pub fn centred_on_multiples(self, resolution_m: f64) -> Bounds {
        // Rounded to the nanometre, so that a map file says `-1.325`, not `-1.3250000000000002`.
        let snap = |v: f64| (((v / resolution_m).floor() - 0.5) * resolution_m * 1e9).round() / 1e9;
        Bounds {
            min: Point2::new(snap(self.min.x), snap(self.min.y)),
            max: self.max,
        }
    }
}

/// A map of `bounds` at `resolution_m` (origin at `bounds.min`, yaw 0; the sides rounded up to
/// whole cells) where every cell a segment crosses is [`OCCUPIED`] and the rest [`FREE`].
///
/// The cells are those of an exact 4-connected grid walk (Amanatides–Woo,
/// [`forklift::raytrace::CellWalk`]), so a wall is one cell thick and without gaps; the parts of a
/// segment outside the bounds are dropped.
pub fn rasterize(
    segments: &[(Point2, Point2)],
    bounds: Bounds,
    resolution_m: f64,
) -> Result<OccupancyMap, GridError> {
    let (min, max) = (bounds.min, bounds.max);
    if !([min.x, min.y, max.x, max.y].iter().all(|v| v.is_finite())
        && min.x < max.x
        && min.y < max.y)
    {
        return Err(GridError::Bounds { min, max });
    }
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return Err(GridError::Resolution(resolution_m));
    }
    let cells = |span: f64| {
        let n = (span / resolution_m - 1e-9).ceil().max(1.0);
        if n > f64::from(u32::MAX) {
            u32::MAX
        } else {
            n as u32
        }
    };
    let (w, h) = (cells(max.x - min.x), cells(max.y - min.y));
    let mut map = OccupancyMap::new(w, h, resolution_m, Pose2::new(min.x, min.y, 0.0), FREE)?;
    let to_cell = |p: Point2| ((p.x - min.x) / resolution_m, (p.y - min.y) / resolution_m);
    for &(a, b) in segments {
        if let Some(walk) = CellWalk::new(to_cell(a), to_cell(b), w, h) {
            for (ix, iy, _) in walk {
                map.set(ix, iy, OCCUPIED);
            }
        }
    }
    Ok(map)
}

/// [`rasterize`], then [`write`]: `yaml_path` and the PGM beside it, a Nav2 map of the
/// segments (what `forkflow sim --export-map` gives a simulated world).
pub fn export(
    segments: &[(Point2, Point2)],
    bounds: Bounds,
    resolution_m: f64,
    yaml_path: &Path,
) -> Result<OccupancyMap, MapError> {
    let map = rasterize(segments, bounds, resolution_m).map_err(|error| MapError::Grid {
        file: yaml_path.display().to_string(),
        error,
    })?;
    write(&map, yaml_path)?;
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_diagonal_is_four_connected_and_stays_inside() {
        let b = Bounds {
            min: Point2::new(0.0, 0.0),
            max: Point2::new(1.0, 0.5),
        };
        // From cell (0, 0) to cell (9, 4), and a horizontal wall along y = 0.45 (row 4).
        let m = rasterize(
            &[
                (Point2::new(0.05, 0.05), Point2::new(0.95, 0.45)),
                (Point2::new(-5.0, 0.45), Point2::new(5.0, 0.45)),
            ],
            b,
            0.1,
        )
        .unwrap();
        assert_eq!((m.width(), m.height()), (10, 5));
        assert_eq!(m.get(0, 0), Some(OCCUPIED));
        assert_eq!(m.get(9, 4), Some(OCCUPIED));
        assert!((0..10).all(|ix| m.get(ix, 4) == Some(OCCUPIED)));
        // 4-connected: each step of the diagonal moves one axis; 10 + 5 − 1 cells of its own
        // (the row-4 ones shared with the wall).
        let mut count = 0;
        for iy in 0..4 {
            for ix in 0..10 {
                if m.get(ix, iy) == Some(OCCUPIED) {
                    count += 1;
                }
            }
        }
        let in_row4 = 10 + 5 - 1 - count;
        assert!((1..=10).contains(&in_row4), "{count}");
        assert_eq!(m.get(9, 0), Some(FREE));
        assert_eq!(m.get(0, 3), Some(FREE));
    }

    #[test]
    fn bounds_around_segments_and_refusals() {
        let s = [(Point2::new(1.0, 2.0), Point2::new(-1.0, 5.0))];
        let b = Bounds::around(&s, 0.5).unwrap();
        assert_eq!(b.min, Point2::new(-1.5, 1.5));
        assert_eq!(b.max, Point2::new(1.5, 5.5));
        assert!(Bounds::around(&[], 1.0).is_none());
        assert!(matches!(
            rasterize(
                &s,
                Bounds {
                    min: b.max,
                    max: b.min
                },
                0.1
            ),
            Err(GridError::Bounds { .. })
        ));
        assert_eq!(rasterize(&s, b, -0.1), Err(GridError::Resolution(-0.1)));
    }
}
