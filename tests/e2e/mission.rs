//! Whole missions through `halo up`.

use crate::harness::*;
use halo_physics::constants::MEAN_MOTION_RADPS;
use halo_physics::cwh::{free_drift, State6};
use halo_world::Scenario;
use std::time::Duration;

fn vec6(a: [f64; 6]) -> State6 {
    State6::from_row_slice(&a)
}

#[test]
fn three_deputies_fly_one_orbit_in_lockstep() {
    let dir = test_dir("one-orbit");
    // Fly the whole orbit even once the chief is fully inspected.
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 6118.0\nend_on_coverage = false\n",
    );
    let mut p = up(
        "one-orbit",
        &dir,
        &["--scenario", sc.to_str().unwrap(), "--agents", "3"],
    );
    let st = p.wait(LONG);
    assert!(st.success(), "halo up failed: {}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["clock"], "lockstep");
    // The default mission flies the shipped learned policy set.
    assert_eq!(s["controller"], "nncs (policy balanced)");
    assert_eq!(s["steps"], 6118);
    assert_eq!(s["sim_time_s"], 6118.0);
    assert_eq!(s["end_reason"], "max-time");
    assert_eq!(s["collisions"], 0);
    assert_eq!(s["ok"], true);
    assert!(
        s["coverage_fraction"].as_f64().unwrap() >= 0.99,
        "{}",
        s["coverage_fraction"]
    );
    assert!(s["wall_time_s"].as_f64().unwrap() > 0.0);
    for id in 1..=3 {
        let a = agent(&s, id);
        assert_eq!(a["status"], "live");
        assert_eq!(a["commands_received"], 6118, "deputy {id} missed ticks");
        assert_eq!(a["late_ticks"], 0);
        let dv = a["delta_v_mps"].as_f64().unwrap();
        assert!(dv > 0.0);
        // Propellant = m·Δv/(Isp·g0) for constant mass.
        let fuel = a["fuel_used_kg"].as_f64().unwrap();
        assert!(
            (fuel - 12.0 * dv / (220.0 * 9.80665)).abs() < 1e-9,
            "{fuel}"
        );
        assert_eq!(a["keep_out_entries"], 0);
        assert!(a["points_inspected"].as_u64().unwrap() > 0);
        assert!(a["min_chief_distance_m"].as_f64().unwrap() >= 10.0);
        assert!(a["min_deputy_distance_m"].as_f64().unwrap() >= 10.0);
        assert_eq!(state(&a["initial_state"]).len(), 6);
    }
    // Every process exited cleanly, and the ground heard every deputy.
    assert!(s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .all(|p| p["outcome"]["kind"] == "exited" && p["outcome"]["code"] == 0));
    let g = read_json(&dir.join("run/ground.json"));
    assert_eq!(g["deputies"].as_array().unwrap().len(), 3);
    for d in g["deputies"].as_array().unwrap() {
        assert!(d["telemetry_messages"].as_u64().unwrap() >= 600, "{d}");
    }
    // stdout is the summary itself (--json).
    let printed: serde_json::Value = serde_json::from_str(
        p.output()
            .lines()
            .skip_while(|l| !l.starts_with('{'))
            .collect::<Vec<_>>()
            .join("\n")
            .as_str(),
    )
    .expect("stdout JSON");
    assert_eq!(printed["steps"], 6118);
}

#[test]
fn free_drift_matches_closed_form_cwh_after_one_orbit() {
    let dir = test_dir("free-drift");
    let mut p = up(
        "free-drift",
        &dir,
        &[
            "--controller",
            "none",
            "--rta",
            "off",
            "--max-time",
            "6118",
            "--seed",
            "11",
        ],
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    let t = s["sim_time_s"].as_f64().unwrap();
    assert_eq!(t, 6118.0);
    for id in 1..=3 {
        let a = agent(&s, id);
        let x0 = vec6(state(&a["initial_state"]));
        let x = vec6(state(&a["final_state"]));
        let closed = free_drift(MEAN_MOTION_RADPS, &x0, t);
        let err = (x - closed).fixed_rows::<3>(0).norm();
        assert!(err < 1e-6, "deputy {id}: {err} m from the closed form");
        assert_eq!(a["delta_v_mps"], 0.0);
    }
}

#[test]
fn same_seed_gives_identical_trajectories_and_matches_in_process_run() {
    let dir = test_dir("determinism");
    let runs: Vec<serde_json::Value> = (0..2)
        .map(|i| {
            let d = dir.join(format!("r{i}"));
            std::fs::create_dir_all(&d).unwrap();
            let mut p = up(&format!("det{i}"), &d, &["--seed", "5", "--agents", "3"]);
            assert!(p.wait(LONG).success(), "{}", p.output());
            read_json(&d.join("run/summary.json"))
        })
        .collect();
    for key in [
        "seed",
        "steps",
        "sim_time_s",
        "coverage_fraction",
        "collisions",
        "agents",
        "events",
        "end_reason",
    ] {
        assert_eq!(runs[0][key], runs[1][key], "{key} differs between runs");
    }
    // The zenoh run equals the same mission flown in one process, bit for bit.
    let mut sc = Scenario::default();
    sc.mission.seed = 5;
    let inproc = halo_mission::fly(&sc).unwrap();
    assert_eq!(runs[0]["steps"], inproc.steps);
    assert_eq!(
        runs[0]["agents"],
        serde_json::to_value(&inproc.agents).unwrap()
    );
}

#[test]
fn sigkilled_deputy_is_marked_lost_and_the_others_continue() {
    let dir = test_dir("sigkill");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 6000.0\nend_on_coverage = false\n",
    );
    let mut p = up("sigkill", &dir, &["--scenario", sc.to_str().unwrap()]);
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=3",
        Duration::from_secs(60),
    );
    std::thread::sleep(Duration::from_millis(500));
    let victim = agent_pid(&procs, 2);
    // SAFETY: kill(2) on a pid our own launcher started.
    assert_eq!(unsafe { libc::kill(victim, libc::SIGKILL) }, 0);
    let st = p.wait(LONG);
    // A process died, so the launcher reports failure — but the mission finished.
    assert!(!st.success());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["steps"], 6000);
    assert_eq!(s["ok"], false);
    let lost = agent(&s, 2);
    assert_eq!(lost["status"], "lost");
    let lost_at = lost["lost_at_s"].as_f64().expect("lost_at_s");
    assert!(lost_at > 0.0 && lost_at < 6000.0, "{lost_at}");
    for id in [1, 3] {
        let a = agent(&s, id);
        assert_eq!(a["status"], "live");
        assert_eq!(
            a["commands_received"], 6000,
            "deputy {id} stopped being served"
        );
    }
    assert!(s["events"]
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e["kind"] == "lost" && e["deputy"] == 2));
    let rec = agent_process(&s, 2);
    assert_eq!(rec["outcome"]["kind"], "signaled");
    assert_eq!(rec["outcome"]["signal"], 9);
}

#[test]
fn late_joining_deputy_is_picked_up() {
    let dir = test_dir("late-join");
    // A deputy started by hand needs its plant key: the run's secret comes
    // from `halo keys`, deputy 3 gets only plant-key-3.
    let (mut p, procs, keys) = up_leaving_room(
        "late-join",
        &dir,
        "[mission]\nmax_time_s = 8000.0\nend_on_coverage = false\n",
        2,
        3,
    );
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=2",
        Duration::from_secs(60),
    );
    std::thread::sleep(Duration::from_millis(300));
    let mut late = hand_started_agent(&dir, &procs, 3, &keys, HandStart::default());
    assert!(p.wait(LONG).success(), "{}", p.output());
    assert!(
        late.wait(Duration::from_secs(30)).success(),
        "{}",
        late.output()
    );
    let s = read_json(&dir.join("run/summary.json"));
    let a3 = agent(&s, 3);
    let joined = a3["joined_at_s"].as_f64().unwrap();
    assert!(joined > 0.0, "deputy 3 joined at {joined}");
    assert_eq!(a3["status"], "live");
    let served = a3["commands_received"].as_u64().unwrap();
    assert_eq!(
        served as f64,
        8000.0 - joined,
        "deputy 3 should answer every tick after joining"
    );
    assert!(late.output().contains("mission ended"));
}

#[test]
fn adversarial_deputies_are_kept_safe_by_the_rta() {
    let dir = test_dir("adversarial");
    // Two whole orbits of attack, even once the chief is fully inspected.
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 12236.0\nend_on_coverage = false\n",
    );
    let mut p = up(
        "adversarial",
        &dir,
        &[
            "--scenario",
            sc.to_str().unwrap(),
            "--controller",
            "adversarial",
            "--agents",
            "3",
        ],
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["steps"], 12236, "two orbits");
    assert_eq!(s["collisions"], 0, "{}", s["events"]);
    assert_eq!(s["rta_set"], "multi");
    for a in s["agents"].as_array().unwrap() {
        assert!(a["min_chief_distance_m"].as_f64().unwrap() >= 10.0, "{a}");
        assert!(a["min_deputy_distance_m"].as_f64().unwrap() >= 10.0, "{a}");
    }
    // Per-constraint violation counts are reported, and no hard one was ever violated.
    let v = s["violations"].as_object().expect("violations");
    assert_eq!(
        v.get("chief_collision")
            .and_then(|x| x.as_u64())
            .unwrap_or(0),
        0
    );
    assert_eq!(
        v.get("deputy_collision")
            .and_then(|x| x.as_u64())
            .unwrap_or(0),
        0
    );
    // The RTA worked for it, and told the ground why.
    let rta = s["rta"].as_array().unwrap();
    assert_eq!(rta.len(), 3);
    assert!(rta
        .iter()
        .all(|r| r["interventions"].as_u64().unwrap() > 100));
    let g = read_json(&dir.join("run/ground.json"));
    let timeline = g["deputies"][0]["rta_timeline"]
        .as_array()
        .expect("timeline");
    assert!(
        timeline.iter().any(|e| e["intervened"] == true
            && e["binding"].as_array().is_some_and(|b| !b.is_empty())
            && e["correction_n"].as_f64().is_some_and(|c| c > 0.0)),
        "{timeline:?}"
    );
}

/// A second mission flown into the same folder flies afresh: the earlier
/// one's world journal is moved aside, not resumed.
#[test]
fn a_mission_flown_into_a_used_folder_starts_afresh() {
    let dir = test_dir("same-out");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 120.0\nend_on_coverage = false\n",
    );
    for round in 0..2 {
        let mut p = up(
            "same-out",
            &dir,
            &["--scenario", sc.to_str().unwrap(), "--agents", "2"],
        );
        let st = p.wait(LONG);
        assert!(st.success(), "round {round}: {}", p.output());
        let s = read_json(&dir.join("run/summary.json"));
        assert_eq!(s["steps"], 120, "round {round}");
        let log = std::fs::read_to_string(dir.join("run/logs/dynamics.log")).unwrap_or_default();
        assert!(
            !log.contains("resumed the mission"),
            "round {round} resumed: {log}"
        );
    }
    assert!(dir.join("run/world.journal.old").exists());
}

#[test]
fn a_docking_mission_on_processes_equals_the_in_process_run_bit_for_bit() {
    let dir = test_dir("docking");
    let mut p = up("docking", &dir, &["--task", "docking", "--seed", "3"]);
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["task"], "docking");
    assert_eq!(s["controller"], "nncs (policy docking)");
    assert_eq!(s["rta_set"], "docking");
    assert_eq!(s["end_reason"], "docking-over");
    assert_eq!(s["hard_violations"], 0);
    assert_eq!(s["violations"]["speed_limit"], 0);
    let a = agent(&s, 1);
    assert_eq!(a["approach"]["outcome"], "docked", "{a}");
    let r0 = vec6(state(&a["initial_state"]));
    let range = r0.fixed_rows::<3>(0).norm();
    assert!((100.0..=150.0).contains(&range), "start {range} m out");
    assert!(a["approach"]["arrival_speed_mps"].as_f64().unwrap() <= 0.2);
    // The zenoh run equals the same mission flown in one process, bit for bit.
    let mut sc = halo_world::scenario::Task::Docking.preset(&[]).unwrap();
    sc.mission.seed = 3;
    let inproc = halo_mission::fly(&sc).unwrap();
    assert_eq!(s["steps"], inproc.steps);
    assert_eq!(s["agents"], serde_json::to_value(&inproc.agents).unwrap());
    // The human summary says how the approach ended.
    let out = dir.join("human");
    let mission = format!("t-docking-human-{}", std::process::id());
    let args = [
        "up",
        "--task",
        "docking",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--mission",
        &mission,
    ];
    let mut p = Proc::spawn("docking-human", &args, Some(&out), &dir.join("human.out"));
    assert!(p.wait(LONG).success(), "{}", p.output());
    let text = p.output();
    assert!(
        text.contains("docked") && text.contains("crashes at the port 0"),
        "{text}"
    );
}
