//! `forkflow route`: the shortest route between two nodes of a road map, its legs, and
//! optionally the route as GeoJSON for a viewer.

use std::path::Path;

use roadmap::{RoadMap, Router};

use crate::exit;

/// `forkflow route <map> --from A --to B [--avoid ID,…] [--json] [--geojson OUT]`.
pub fn run(
    map_path: &Path,
    from: &str,
    to: &str,
    avoid: &[u64],
    json: bool,
    geojson_out: Option<&Path>,
) -> u8 {
    let map = match RoadMap::load(map_path) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}");
            eprintln!("error: {} problem(s) found; no route", e.0.len());
            return exit::BAD_INPUT;
        }
    };
    let (a, b) = match (map.find(from), map.find(to)) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {}: {e}", map_path.display());
            return exit::BAD_INPUT;
        }
    };
    let mut blocked = vec![false; map.edges.len()];
    for &id in avoid {
        let mut any = false;
        for e in map.edges_by_id(id) {
            blocked[e] = true;
            any = true;
        }
        if !any {
            eprintln!(
                "error: --avoid {id}: no edge {id} in {}",
                map_path.display()
            );
            return exit::BAD_INPUT;
        }
    }
    let mut router = Router::new();
    let r = match router.route(&map, a, b, |e| blocked[e]) {
        Ok(r) => r,
        Err(e) => {
            if json {
                println!(
                    "{}",
                    serde_json::json!({ "from": from, "to": to, "found": false, "reason": e.to_string() })
                );
            } else {
                eprintln!("{from} → {to}: {e}");
            }
            return exit::FAILED;
        }
    };
    let legs = r.legs(&map);
    if let Some(out) = geojson_out {
        let text = r.to_geojson(&map).to_string();
        if let Err(e) = std::fs::write(out, text + "\n") {
            eprintln!("error: cannot write {}: {e}", out.display());
            return exit::FAILED;
        }
    }
    let name = |n: usize| map.nodes[n].label();
    if json {
        let legs_json: Vec<serde_json::Value> = legs
            .iter()
            .map(|l| {
                let e = &map.edges[l.edge];
                serde_json::json!({
                    "edge": e.label(),
                    "from": name(e.from),
                    "to": name(e.to),
                    "length_m": e.length_m,
                    "width_m": e.width_m,
                    "speed_mps": e.speed_mps,
                    "lanes": e.lanes,
                    "door": e.door,
                    "turn_rad": l.turn_rad,
                    "rotate": l.rotate,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "from": name(a),
                "to": name(b),
                "found": true,
                "nodes": r.nodes.iter().map(|&n| name(n)).collect::<Vec<_>>(),
                "edges": r.edges.iter().map(|&e| map.edges[e].label()).collect::<Vec<_>>(),
                "length_m": r.length_m,
                "drive_s": r.drive_s,
                "cost_s": r.cost_s,
                "legs": legs_json,
            })
        );
        return exit::OK;
    }
    println!(
        "{} → {}: {:.1} m, {:.1} s at the speed limits ({:.1} s with doors and penalties), {} legs",
        name(a),
        name(b),
        r.length_m,
        r.drive_s,
        r.cost_s,
        legs.len()
    );
    println!(
        "  {:<6} {:<12} {:<12} {:>8} {:>8} {:>8} {:>6}  notes",
        "edge", "from", "to", "length", "width", "speed", "lanes"
    );
    for l in &legs {
        let e = &map.edges[l.edge];
        let mut notes = Vec::new();
        if l.rotate {
            notes.push(format!(
                "turn {:+.0}° in place first",
                l.turn_rad.to_degrees()
            ));
        }
        if let Some(d) = &e.door {
            notes.push(format!("door {d}"));
        }
        println!(
            "  {:<6} {:<12} {:<12} {:>6.1} m {:>6.2} m {:>4.1} m/s {:>6}  {}",
            e.label(),
            name(e.from),
            name(e.to),
            e.length_m,
            e.width_m,
            e.speed_mps,
            e.lanes,
            notes.join(", ")
        );
    }
    exit::OK
}
