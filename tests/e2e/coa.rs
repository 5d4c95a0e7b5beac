//! Courses of action on a flying fleet: `halo ground coa` predicts every
//! course from the deputies' journals and the world journal, `coa select`
//! flies one, and `coa check` compares its prediction with the flight:
//! equal to the bit in lockstep without noise, a stated error with it.

use crate::harness::*;
use crate::operator::{console, json_line};
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

/// A three-deputy mission in paced lockstep (deterministic, and slow enough
/// to command), once deputy 3 is on the radio.
fn fleet(name: &str, extra: &[&str]) -> (std::path::PathBuf, Proc) {
    let dir = test_dir(name);
    let mut args = vec!["--agents", "3", "--clock", "lockstep:20"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&[
        "--set",
        "mission.max_time_s=1000000",
        "--set",
        "mission.end_on_coverage=false",
    ]);
    let p = up(name, &dir, &args);
    wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/agent-3.log"),
        "on the radio",
        Duration::from_secs(60),
    );
    (dir, p)
}

/// `halo ground coa check FILE --json`, once every predicted tick has flown.
fn checked(dir: &Path, file: &str) -> Value {
    let until = Instant::now() + Duration::from_secs(120);
    for n in 0.. {
        let (code, out) = console(
            dir,
            &format!("coa-check-{n}"),
            &["coa", "check", file, "--json"],
        );
        assert_eq!(code, 0, "{out}");
        let c = json_line(&out);
        if c["compared"] == c["predicted"] {
            return c;
        }
        assert!(
            Instant::now() < until,
            "the flight did not reach the prediction's end: {c}"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    unreachable!()
}

fn number_of(table: &Value, name_starts: &str) -> u64 {
    table["courses"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| {
            c["course"]["name"]
                .as_str()
                .unwrap()
                .starts_with(name_starts)
        })
        .unwrap_or_else(|| panic!("no course {name_starts}: {table}"))["number"]
        .as_u64()
        .unwrap()
}

#[test]
fn courses_of_action_are_predicted_and_the_selected_one_is_flown_to_the_bit() {
    let (dir, _up) = fleet("coa", &[]);
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let plan = dir.join("box.toml");
    std::fs::write(
        &plan,
        "name = \"box\"\narrive_m = 2.0\n[[waypoint]]\nr_hill_m = [60.0, 0.0, 0.0]\n[[waypoint]]\nr_hill_m = [0.0, 60.0, 0.0]\n",
    )
    .unwrap();
    let plan = plan.to_str().unwrap();
    let base = [
        "coa",
        "--run",
        run,
        "--deputy",
        "2",
        "--horizon",
        "60",
        "--plan",
        plan,
    ];

    // A row per course: each policy set, the classical controllers, park, abort, the plan.
    let mut args = base.to_vec();
    args.push("--json");
    let (code, out) = console(&dir, "coa-table", &args);
    assert_eq!(code, 0, "{out}");
    let table = json_line(&out);
    let courses = table["courses"].as_array().unwrap();
    let names: Vec<&str> = courses
        .iter()
        .map(|c| c["course"]["name"].as_str().unwrap())
        .collect();
    for want in [
        "policy set balanced",
        "controller baseline",
        "controller nmt",
        "controller none",
        "override park",
        "override abort",
        "plan box",
    ] {
        assert!(
            names.iter().any(|n| n.starts_with(want)),
            "{want} missing: {names:?}"
        );
    }
    for (i, c) in courses.iter().enumerate() {
        assert_eq!(c["number"], i as u64 + 1);
        if c["refused"].is_null() {
            assert_eq!(
                c["points"].as_array().unwrap().len(),
                60,
                "{}",
                c["course"]["name"]
            );
            assert!(c["min_chief_m"].as_f64().unwrap() > 0.0);
        } else {
            assert!(c["points"].as_array().unwrap().is_empty());
        }
    }
    let mut ranking: Vec<u64> = table["ranking"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    ranking.sort();
    assert_eq!(ranking, (1..=courses.len() as u64).collect::<Vec<_>>());
    let (code, human) = console(&dir, "coa-human", &base);
    assert_eq!(code, 0, "{human}");
    assert!(
        human.contains("Courses of action for deputy 2") && human.contains("plan box"),
        "{human}"
    );

    // A malformed plan is refused before anything is sent.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[[waypoint]]\nr_hill_m = [1.0, 2.0]\n").unwrap();
    let (code, out) = console(
        &dir,
        "coa-bad",
        &[
            "coa",
            "--run",
            run,
            "--deputy",
            "2",
            "--plan",
            bad.to_str().unwrap(),
            "select",
            "1",
        ],
    );
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("is not valid"), "{out}");
    let (code, out) = console(
        &dir,
        "coa-none",
        &["coa", "--run", run, "--deputy", "2", "select", "99"],
    );
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("there is no course 99"), "{out}");
    let (_, hist) = console(&dir, "history-before", &["history", "--run", run, "--json"]);
    assert!(
        !hist.contains("set-policy") && !hist.contains("fly-plan"),
        "nothing was sent: {hist}"
    );

    // Select the manual plan: it is flown through the station, its
    // prediction from the tick it was first flown is saved...
    let k = number_of(&table, "plan box").to_string();
    let mut args = base.to_vec();
    args.extend(["select", k.as_str(), "--json"]);
    let (code, out) = console(&dir, "coa-select", &args);
    assert_eq!(code, 0, "{out}");
    let sel = json_line(&out);
    let file = sel["file"].as_str().unwrap().to_string();
    assert!(
        sel["tick"].as_u64().unwrap() > 0 && sel["refused"].is_null(),
        "{sel}"
    );
    let (_, hist) = console(&dir, "history-after", &["history", "--run", run, "--json"]);
    let rows = json_line(&hist)["rows"].as_array().unwrap().clone();
    let flown = rows
        .iter()
        .find(|r| r["command"].get("fly-plan").is_some())
        .unwrap_or_else(|| panic!("the plan in the history: {hist}"));
    assert_eq!(
        flown["command"]["fly-plan"]["waypoints"],
        serde_json::json!([[60.0, 0.0, 0.0], [0.0, 60.0, 0.0]])
    );
    assert_eq!(
        (
            flown["operator"].as_str(),
            flown["status"].as_str(),
            flown["deputy"].as_u64()
        ),
        (Some("operator"), Some("applied"), Some(2))
    );
    // ...and equals the flight, every state to the bit.
    let c = checked(&dir, &file);
    assert_eq!(c["exact"], true, "{c}");
    assert_eq!(c["max_position_error_m"], 0.0, "{c}");
    assert_eq!(c["delta_v_predicted_mps"], c["delta_v_flown_mps"], "{c}");
    assert!(
        c["delta_v_flown_mps"].as_f64().unwrap() > 0.0,
        "the plan flies: {c}"
    );
}

#[test]
fn with_sensor_noise_a_prediction_s_error_against_the_flight_is_reported() {
    let noisy = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/realistic-sensors.toml"
    );
    let (dir, _up) = fleet("coa-noise", &["--scenario", noisy]);
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let (code, out) = console(
        &dir,
        "coa-table",
        &[
            "coa",
            "--run",
            run,
            "--deputy",
            "1",
            "--horizon",
            "60",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{out}");
    let k = number_of(&json_line(&out), "controller baseline").to_string();
    let (code, out) = console(
        &dir,
        "coa-select",
        &[
            "coa",
            "--run",
            run,
            "--deputy",
            "1",
            "--horizon",
            "60",
            "select",
            &k,
            "--json",
        ],
    );
    assert_eq!(code, 0, "{out}");
    let file = json_line(&out)["file"].as_str().unwrap().to_string();
    let c = checked(&dir, &file);
    // The prediction cannot know the noise to come: close, not equal.
    assert_eq!(c["exact"], false, "{c}");
    let err = c["max_position_error_m"].as_f64().unwrap();
    assert!(
        err > 0.0 && err < 25.0,
        "1 m sensor noise over a minute: {c}"
    );
    let (code, human) = console(&dir, "coa-check-human", &["coa", "check", &file]);
    assert_eq!(code, 0);
    assert!(human.contains("position error: max"), "{human}");
}
