//! A recording as a viewer finds it, read by the official MCAP reader for Python with its
//! protobuf decoder (`cli/tests/clients/mcap`, from PyPI): Foxglove's own schemas beside
//! forkflow's channels, so it opens as a 3D scene; and still an exact replay.

mod common;

use std::process::Command;

/// `forkflow run --record` of the default graph: zstd chunks; `/tf`, the scan, the costmap (5 Hz
/// of graph time), the path and the footprint in Foxglove's schemas, which the protobuf decoder
/// reads from the schemas the file carries, agreeing with forkflow's own channels; the obstacle
/// points as digests; and the replay is exact, the lidar stage's points included.
#[test]
fn a_recording_holds_foxglove_schemas_that_mcaps_own_reader_decodes_and_replays_exactly() {
    let test =
        "a_recording_holds_foxglove_schemas_that_mcaps_own_reader_decodes_and_replays_exactly";
    let (python, dir) = match common::pip_client("mcap") {
        Ok(p) => p,
        Err(why) => return common::skip(test, &why),
    };
    let robot = format!("rec-{}", std::process::id());
    let rec = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{robot}.mcap"));
    let rec_s = rec.to_string_lossy().into_owned();
    let listen = format!("tls/127.0.0.1:{}", common::free_port());
    let (code, out, err) = common::forkflow(&[
        "run",
        "dataflow.yml",
        "--speed",
        "20",
        "--json",
        "--robot",
        &robot,
        "--listen",
        &listen,
        "--record",
        &rec_s,
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(common::json_line(&out)["success"], true);

    let o = Command::new(python)
        .arg(dir.join("summary.py"))
        .arg(&rec)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = common::json_line(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(v["compressions"], serde_json::json!(["zstd"]));
    let ch = &v["channels"];
    let own = |output: &str| &ch[format!("forkflow/{robot}/{output}")];
    for (topic, schema) in [
        ("/tf".to_string(), "foxglove.FrameTransform"),
        (format!("/{robot}/scan"), "foxglove.LaserScan"),
        (format!("/{robot}/costmap"), "foxglove.Grid"),
        (format!("/{robot}/path"), "foxglove.PosesInFrame"),
        (format!("/{robot}/footprint"), "foxglove.SceneUpdate"),
    ] {
        let c = &ch[&topic];
        assert_eq!(
            (
                c["schema"].as_str(),
                c["schema_encoding"].as_str(),
                c["message_encoding"].as_str()
            ),
            (Some(schema), Some("protobuf"), Some("protobuf")),
            "{topic}: {c}"
        );
    }
    // One panel message per message of forkflow's: a scan per scan, a transform per pose, a
    // footprint per FSM state; the costmap at 5 Hz of the stack's 20 (one in four, ± the ends).
    assert_eq!(
        ch[format!("/{robot}/scan")]["count"],
        own("bridge/scan")["count"]
    );
    assert_eq!(ch["/tf"]["count"], own("bridge/pose")["count"]);
    assert_eq!(
        ch[format!("/{robot}/footprint")]["count"],
        own("fsm/state")["count"]
    );
    let grids = own("costmap/grid")["count"].as_f64().unwrap();
    let panel_grids = ch[format!("/{robot}/costmap")]["count"].as_f64().unwrap();
    assert!(
        (panel_grids - grids / 4.0).abs() <= 2.0,
        "{panel_grids} panel grids of {grids}"
    );
    // What the decoder reads is the scene: 1081 beams from -135° to 135° at the lidar's mount,
    // in the robot's base frame; a 200 × 200 costmap of one byte a cell; the last pose at the goal.
    let scan = &ch[format!("/{robot}/scan")]["first"];
    assert_eq!(scan["ranges"].as_array().map(Vec::len), Some(1081));
    assert_eq!(scan["frameId"], format!("{robot}/base"));
    let deg = |k: &str| scan[k].as_f64().unwrap().to_degrees();
    assert!(
        (deg("startAngle") + 135.0).abs() < 1e-3 && (deg("endAngle") - 135.0).abs() < 1e-3,
        "{scan}"
    );
    assert_eq!(scan["pose"]["position"]["x"], 0.4);
    let grid = &ch[format!("/{robot}/costmap")]["first"];
    assert_eq!(grid["columnCount"], 200);
    assert_eq!(grid["cellStride"], 1);
    let tf = &ch["/tf"]["last"];
    assert_eq!(
        (tf["parentFrameId"].as_str(), tf["childFrameId"].as_str()),
        (Some("map"), Some(&*format!("{robot}/base")))
    );
    let (gx, gy) = common::goal_of("sim/scenarios/right_obstacle.yml");
    let (x, y) = (
        tf["translation"]["x"].as_f64().unwrap(),
        tf["translation"]["y"].as_f64().unwrap_or(0.0),
    );
    assert!(
        (x - gx).hypot(y - gy) < 0.2,
        "the last transform is not at the goal: {tf}"
    );
    // The obstacle points are digests; the replay makes them again and checks every one.
    assert_eq!(own("lidar/points")["schema"], "forkflow.digest");
    let (code, out, err) = common::forkflow(&["replay", &rec_s, "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    let r = common::json_line(&out);
    assert_eq!(r["first_difference"], serde_json::Value::Null, "{r}");
    let lidar = r["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node"] == "lidar")
        .unwrap()
        .clone();
    assert_eq!(lidar["identical"], own("lidar/points")["count"], "{lidar}");
    assert_eq!(lidar["recorded"], lidar["identical"], "{lidar}");
    let _ = std::fs::remove_file(&rec);
}
