//! A forklift parked at a parking place of a road map: the world of one forklift of a fleet.

use config::Diagnostics;
use roadmap::{NodeIx, RoadMap};
use sim::Scenario;

/// Forklift `k`'s world (`robot`, its own sensor seeds): the whole map of `map_file`, the
/// forklift parked at `home`, facing its dead end; the time limit `time_limit_s`.
pub fn parked_scenario(
    map_file: &std::path::Path,
    map: &RoadMap,
    home: NodeIx,
    robot: &str,
    k: usize,
    time_limit_s: f64,
) -> Result<Scenario, Diagnostics> {
    let out = map
        .edges
        .iter()
        .find(|e| e.from == home)
        .map(|e| map.nodes[e.to].label())
        .ok_or_else(|| {
            Diagnostics::from(config::Source::new(robot, "").error(format!(
                "parking place {} has no way out",
                map.nodes[home].label()
            )))
        })?;
    let text = format!(
        "name: {robot}\nmap: {{ file: {:?}, from: {:?}, to: {:?} }}\nspeed: 1.5\ntime_limit_s: {}\n\
         lidar: {{ seed: {} }}\nlocalization: {{ seed: {} }}\nodometry: {{ seed: {} }}\n",
        map_file.display().to_string(),
        map.nodes[home].label(),
        out,
        time_limit_s,
        7 + 100 * k,
        11 + 100 * k,
        13 + 100 * k,
    );
    let mut sc = Scenario::from_source(config::Source::new(robot, &text))?;
    // Parked as it drove in: facing the dead end (its forks, behind, in the corridor).
    let (h, o) = (sc.start.position(), sc.corridor.points[1]);
    sc.start = msgs::Pose2::new(h.x, h.y, (h.y - o.y).atan2(h.x - o.x));
    Ok(sc)
}
