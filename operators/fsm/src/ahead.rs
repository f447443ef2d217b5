//! The blocked/clear measure along the corridor centre, read from a costmap.

use msgs::{CostGrid, Mission, Point2, cost};

use crate::input::PathAhead;
use crate::params::FsmParams;

/// Reads `grid` along the mission's centre line around the control point at `position`: from
/// [`FsmParams::look_behind_m`] behind its projection to [`FsmParams::clear_look_ahead_m`]
/// ahead, but no further than the goal's projection (what lies past the goal is not in the way),
/// every half cell.
///
/// A sample blocks when its cell costs at least [`FsmParams::blocking_cost`]; unknown cells and
/// samples outside the grid say nothing. The result is [`PathAhead::UNKNOWN`] when no sample
/// fell on a known cell (or the mission or grid is unusable).
///
/// Note: with the default threshold (inscribed), a corridor so narrow that its own walls inflate
/// the centre line to inscribed cost reads as blocked everywhere; there the costmap should not
/// count the corridor walls on this line, or the threshold must be lethal.
pub fn path_ahead(
    grid: &CostGrid,
    mission: &Mission,
    position: Point2,
    params: &FsmParams,
) -> PathAhead {
    let centre = &mission.corridor.centre;
    let step_m = 0.5 * grid.resolution_m;
    if !(step_m.is_finite() && step_m > 0.0) {
        return PathAhead::UNKNOWN;
    }
    let (Some(robot), Some(goal)) = (
        msgs::polyline::project(centre, position),
        msgs::polyline::project(centre, mission.goal),
    ) else {
        return PathAhead::UNKNOWN;
    };
    let s0 = robot.s_m;
    let start = (s0 - params.look_behind_m).max(0.0);
    let end = (s0 + params.clear_look_ahead_m)
        .min(goal.s_m)
        .min(msgs::polyline::length(centre));

    let mut out = PathAhead::UNKNOWN;
    let mut k = 0u32;
    loop {
        let s = (start + f64::from(k) * step_m).min(end);
        if s < start {
            break; // the goal lies behind the stretch: nothing to read
        }
        let known = msgs::polyline::point_at(centre, s)
            .and_then(|p| grid.cost_at(p))
            .filter(|c| *c != cost::UNKNOWN);
        if let Some(c) = known {
            out.observed = true;
            if c >= params.blocking_cost {
                if s < s0 {
                    out.obstacle_beside = true;
                } else {
                    out.obstacle_ahead_m = Some(s - s0);
                    break;
                }
            }
        }
        if s >= end {
            break;
        }
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Corridor, Direction, FixedVec, Header};

    fn mission(goal_x: f64) -> Box<Mission> {
        let mut m: Box<Mission> = msgs::zeroed_box();
        m.header = Header::default();
        m.corridor = Corridor {
            centre: FixedVec::from_slice(&[Point2::new(0.0, 0.0), Point2::new(20.0, 0.0)]).unwrap(),
            width_m: 3.0,
        };
        m.goal = Point2::new(goal_x, 0.0);
        m.direction = Direction::Forward;
        m
    }

    /// A 20 m × 4 m free grid at 0.1 m, origin (0, −2), with lethal cells at the given x.
    fn grid(lethal_x: &[f64]) -> Box<CostGrid> {
        let mut g: Box<CostGrid> = msgs::zeroed_box();
        g.origin = Point2::new(0.0, -2.0);
        g.resolution_m = 0.1;
        g.width = 200;
        g.height = 40;
        g.cells.resize(200 * 40, cost::FREE).unwrap();
        for &x in lethal_x {
            if let Some((ix, iy)) = g.cell_of(Point2::new(x, 0.0)) {
                g.cells[(iy * 200 + ix) as usize] = cost::LETHAL;
            }
        }
        g
    }

    #[test]
    fn reads_the_first_obstacle_ahead_and_what_is_beside() {
        let p = FsmParams::default();
        let m = mission(19.0);
        let a = path_ahead(&grid(&[]), &m, Point2::new(5.0, 0.3), &p);
        assert_eq!(a, PathAhead::CLEAR);
        let a = path_ahead(&grid(&[7.55, 8.55]), &m, Point2::new(5.0, 0.3), &p);
        // Cell [7.5, 7.6): the first half-cell sample inside it is at s = 7.5.
        let d = a.obstacle_ahead_m.unwrap();
        assert!((d - 2.5).abs() < 0.051, "{d}");
        assert!(!a.obstacle_beside);
        // Past it by 0.5 m: it is beside the body (under the forks), nothing ahead.
        let a = path_ahead(&grid(&[7.55]), &m, Point2::new(8.05, -0.4), &p);
        assert!(a.obstacle_beside && a.obstacle_ahead_m.is_none() && a.observed);
        assert!(!a.clear_within(p.clear_look_ahead_m));
        // Beyond look_behind: clear again.
        let a = path_ahead(&grid(&[7.55]), &m, Point2::new(8.9, 0.0), &p);
        assert_eq!(a, PathAhead::CLEAR);
    }

    #[test]
    fn stops_at_the_goal_and_outside_the_grid_knows_nothing() {
        let p = FsmParams::default();
        // An obstacle 0.5 m past a goal at 10 m is not in the way.
        let a = path_ahead(&grid(&[10.55]), &mission(10.0), Point2::new(8.0, 0.0), &p);
        assert_eq!(a, PathAhead::CLEAR);
        let mut g = grid(&[]);
        g.origin = Point2::new(100.0, 100.0);
        assert_eq!(
            path_ahead(&g, &mission(19.0), Point2::new(5.0, 0.0), &p),
            PathAhead::UNKNOWN
        );
        g.resolution_m = 0.0;
        assert_eq!(
            path_ahead(&g, &mission(19.0), Point2::new(5.0, 0.0), &p),
            PathAhead::UNKNOWN
        );
    }
}
