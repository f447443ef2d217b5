//! `forkflow sim --random N --seed S`: generated corridors run as a batch, `--jobs` in
//! parallel with the same results in the same order, `--save` to rerun a case by name, and the
//! bad flags refused before anything runs.

mod common;

use common::{forkflow, root};

/// The JSON lines of `out`, each without its wall time (the one figure a run on another thread
/// may change).
fn lines_without_wall_time(out: &str) -> Vec<serde_json::Value> {
    out.lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).expect("JSON");
            v.as_object_mut().expect("an object").remove("wall_time_s");
            v
        })
        .collect()
}

#[test]
fn a_batch_on_two_threads_is_the_batch_on_one_in_the_same_order_and_a_saved_case_reruns_by_name() {
    let args = ["sim", "--random", "4", "--seed", "3", "--json"];
    let (code1, one, err1) = forkflow(&[&args[..], &["--jobs", "1"]].concat());
    let (code2, two, err2) = forkflow(&[&args[..], &["--jobs", "2"]].concat());
    assert!(code1 <= 1 && code2 <= 1, "{err1}\n{err2}");
    assert_eq!(code1, code2);
    let (a, b) = (lines_without_wall_time(&one), lines_without_wall_time(&two));
    assert_eq!(a.len(), 4, "{one}");
    assert_eq!(a, b, "two threads changed a result");
    let names: Vec<&str> = a
        .iter()
        .map(|v| v["scenario"].as_str().expect("a name"))
        .collect();
    assert_eq!(
        names,
        ["random_3_0", "random_3_1", "random_3_2", "random_3_3"]
    );
    for v in &a {
        let g = &v["generated"];
        assert_eq!(g["name"], v["scenario"], "{v}");
        assert!(g["narrowest_gap_m"].as_f64().is_some(), "{v}");
    }
    // Saved, the second case reruns by name with the same result.
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("random-{}", std::process::id()));
    let dir_s = dir.to_string_lossy().into_owned();
    let (code, _, err) = forkflow(&[
        "sim", "--random", "2", "--seed", "3", "--save", &dir_s, "--json",
    ]);
    assert!(code <= 1, "{err}");
    let file = dir.join("random_3_1.yml");
    let text = std::fs::read_to_string(&file).expect("the case's file");
    assert!(
        text.starts_with("# Generated: `forkflow sim --random` family seed 3, case 1."),
        "{text}"
    );
    let (_, again, err) = forkflow(&["sim", &file.to_string_lossy(), "--json"]);
    let mut again = lines_without_wall_time(&again);
    assert_eq!(again.len(), 1, "{err}");
    let mut batch = a[1].clone();
    batch.as_object_mut().unwrap().remove("generated");
    assert_eq!(again.remove(0), batch);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_summary_counts_the_batch_by_narrowest_gap() {
    let (code, out, err) = forkflow(&["sim", "--random", "3", "--seed", "11"]);
    assert!(code <= 1, "{err}");
    assert!(
        out.starts_with("3 generated corridors (family seed 11, narrowest gap from 1.20 m): "),
        "{out}"
    );
    assert!(
        out.contains("narrowest gap   cases   reached   failed"),
        "{out}"
    );
    // The rows' cases add up to the batch.
    let cases: usize = out
        .lines()
        .skip_while(|l| !l.starts_with("narrowest gap"))
        .skip(1)
        .take_while(|l| !l.is_empty())
        .filter_map(|l| l.split_whitespace().rev().nth(2)?.parse::<usize>().ok())
        .sum();
    assert_eq!(cases, 3, "{out}");
}

#[test]
fn bad_batch_flags_are_refused_before_anything_runs() {
    for (args, said) in [
        (&["sim", "--random", "0"][..], "--random must be at least 1"),
        (
            &["sim", "--random", "3", "--min-gap", "-1"][..],
            "--min-gap must be a number of metres from 1.2",
        ),
        (
            &["sim", "--random", "3", "--min-gap", "1.0"][..],
            "--min-gap must be a number of metres from 1.2",
        ),
        (
            &["sim", "sim/scenarios/blocked.yml", "--jobs", "0"][..],
            "--jobs must be at least 1",
        ),
        (
            &["sim", "sim/scenarios/blocked.yml", "--min-gap", "1.5"][..],
            "--random",
        ),
    ] {
        let (code, out, err) = forkflow(args);
        assert_eq!(code, 2, "{args:?}: {out}{err}");
        assert!(out.is_empty(), "{args:?} ran something: {out}");
        assert!(err.contains(said), "{args:?}: {err}");
    }
    // Nothing saved either, when the family is refused.
    let dir = root()
        .join("target")
        .join(format!("never-{}", std::process::id()));
    let (code, _, _) = forkflow(&["sim", "--random", "0", "--save", &dir.to_string_lossy()]);
    assert_eq!(code, 2);
    assert!(!dir.exists());
}

/// The CI family: 80 generated corridors (seeds 4 and 6, 40 cases each: straight, bending and
/// L-shaped, loaded and not, gaps from 1.20 m unloaded and 1.31 m loaded, seven closed, moving
/// boxes), each reaching its goal — or, closed, stopping safely short of the box — with no
/// collision and no corridor violation.
///
/// One known exception, named: `random_6_12` (straight, 1.81 m) meets its first box late (0.6 m
/// ahead on the centre line), stops wedged beside it, its three back-outs are "way back blocked"
/// at once, and it waits for a way; the stack before the turn in place got away along the
/// centre line after its back-outs, this one is stopped again each time and times out
/// (docs/known-limits.md: wedged). It must still touch nothing and stop saying so. (The
/// exception before it, `random_6_3`, loaded at an L's bend, now reaches its goal.)
#[test]
fn the_generated_family_reaches_every_goal_through_gaps_down_to_the_minimum() {
    let mut narrowest: f64 = f64::INFINITY;
    let mut narrowest_loaded: f64 = f64::INFINITY;
    let mut closed = 0;
    for seed in ["4", "6"] {
        let (code, out, err) = forkflow(&["sim", "--random", "40", "--seed", seed, "--json"]);
        let lines = lines_without_wall_time(&out);
        assert_eq!(lines.len(), 40, "{err}");
        for v in &lines {
            let g = &v["generated"];
            if v["scenario"] == "random_6_12" && v["success"] == false {
                assert_eq!(v["collisions"], 0, "{v}");
                assert_eq!(v["recoveries"].as_array().map(Vec::len), Some(3), "{v}");
                assert!(
                    v["reason"].as_str().unwrap_or("").contains("time limit"),
                    "{v}"
                );
                continue;
            }
            assert_eq!(v["success"], true, "{}: {}", v["scenario"], v["reason"]);
            assert_eq!(v["collisions"], 0, "{v}");
            assert_eq!(v["corridor_violations"], 0, "{v}");
            let gap = g["narrowest_gap_m"].as_f64().expect("a gap");
            if g["closed"] == true {
                closed += 1;
            } else if g["loaded"] == true {
                narrowest_loaded = narrowest_loaded.min(gap);
            } else {
                narrowest = narrowest.min(gap);
            }
        }
        // Exit 1 only for the named exception.
        let failed = lines.iter().filter(|v| v["success"] == false).count();
        assert_eq!(code, if failed == 0 { 0 } else { 1 }, "{err}");
    }
    // The family reaches down to its minimum gaps: 1.2 m unloaded, 1.3 m loaded.
    assert!(narrowest < 1.22, "{narrowest}");
    assert!(narrowest_loaded < 1.32, "{narrowest_loaded}");
    assert!(closed >= 5, "{closed}");
}

/// Runs the kept case `cli/tests/scenarios/NAME.yml`, asserts it reached its goal touching
/// nothing, and returns its FSM states.
fn kept_case_succeeds(name: &str) -> Vec<serde_json::Value> {
    let file = root().join(format!("cli/tests/scenarios/{name}.yml"));
    let (code, out, err) = forkflow(&["sim", &file.to_string_lossy(), "--json"]);
    assert_eq!(code, 0, "{err}\n{out}");
    let v = &lines_without_wall_time(&out)[0];
    assert_eq!(v["success"], true, "{v}");
    assert_eq!(v["collisions"], 0);
    assert_eq!(v["corridor_violations"], 0);
    v["states"].as_array().expect("states").clone()
}

/// A generated case kept by name (`cli/tests/scenarios/turn_before_gap.yml`, seed 1 case 9):
/// stopped at an angle beside a box, where the tracker's QP has no solution and backing out is
/// blocked, the forklift reaches its goal by turning in place towards the planner's path first
/// (without the turn it waited there until the time limit), touching nothing.
#[test]
fn stopped_at_an_angle_beside_a_box_the_forklift_turns_in_place_and_gets_through() {
    let states = kept_case_succeeds("turn_before_gap");
    let turned = states.windows(2).any(|w| {
        w[0]["state"] == "rotate"
            && w[0]["cause"]
                .as_str()
                .is_some_and(|c| c.starts_with("turning in place first: the way through leaves"))
            && w[1]["state"] == "avoid"
            && w[1]["cause"]
                .as_str()
                .is_some_and(|c| c.starts_with("facing the planner's path within"))
    });
    assert!(turned, "{states:?}");
}

/// A generated case kept by name (`cli/tests/scenarios/short_of_goal.yml`, seed 1 case 846):
/// an avoidance ends near the goal with the forklift 0.35 m off the centre line, which ends
/// beside the goal. The forklift says it stands short of the goal, backs out for a run-up and
/// arrives on the planner's path, touching nothing (it stood in Move until the time limit).
#[test]
fn short_of_the_goal_the_forklift_backs_out_for_a_run_up_and_arrives() {
    let states = kept_case_succeeds("short_of_goal");
    let cause = |w: &serde_json::Value, prefix: &str| {
        w["cause"].as_str().is_some_and(|c| c.starts_with(prefix))
    };
    let run_up = states.windows(2).any(|w| {
        w[0]["state"] == "stop"
            && cause(&w[0], "end of the centre line")
            && w[1]["state"] == "recover"
            && cause(&w[1], "short of the goal; backing out for a run-up")
    });
    assert!(run_up, "{states:?}");
}
