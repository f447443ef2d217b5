//! Geometry on a corridor's centre line (a polyline in the direction of travel).

use msgs::polyline::{MIN_SEGMENT_M, length, project};
use msgs::{Direction, Mission, Point2, wrap_angle};

use crate::cause::MissionError;

/// Checks what the FSM relies on: at least two finite vertices spanning a non-zero length, a
/// finite goal.
pub(crate) fn validate(mission: &Mission) -> Result<(), MissionError> {
    let centre = &mission.corridor.centre;
    if centre.len() < 2 {
        return Err(MissionError::TooFewPoints(centre.len()));
    }
    let finite = |p: &Point2| p.x.is_finite() && p.y.is_finite();
    if !centre.iter().all(finite) || !finite(&mission.goal) {
        return Err(MissionError::NonFinite);
    }
    if length(centre) < MIN_SEGMENT_M {
        return Err(MissionError::ZeroLength);
    }
    Ok(())
}

/// The heading the robot must have to drive along the corridor from `position`: the tangent of
/// the nearest segment, turned by π when the mission drives forks first.
pub(crate) fn desired_heading(mission: &Mission, position: Point2) -> Option<f64> {
    let tangent = project(&mission.corridor.centre, position)?.heading_rad;
    Some(match mission.direction {
        Direction::Forward => tangent,
        Direction::Reverse => wrap_angle(tangent + std::f64::consts::PI),
    })
}
