//! Scenario files: the embedded default, strictness, ranges and `--set`.

use super::*;

#[test]
fn default_file_is_the_default_scenario() {
    let s = Scenario::from_toml(DEFAULT_SCENARIO_TOML, "default.toml").unwrap();
    assert_eq!(s, Scenario::default());
}

#[test]
fn serialised_scenario_parses_back() {
    let mut s = Scenario::default();
    s.sun.theta0_rad = Some(1.0);
    s.initial.deputy.push(InitialDeputy {
        id: 2,
        state: [60.0, 0.0, 0.0, 0.0, 0.1, 0.0],
    });
    let back = Scenario::from_toml(&s.to_toml(), "x").unwrap();
    assert_eq!(back, s);
}

#[test]
fn set_overrides_any_field_and_refuses_what_is_not_a_field() {
    let sets = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let sc = Scenario::load_with(
        None,
        &sets(&[
            "mission.seed=7",
            "sensors.position_sigma_m = 1.5",
            "rta.set=inspection-1v1",
            "rta.params.speed_limit.v0_mps=0.3",
            "initial.deputy=[{id = 2, state = [60.0, 0.0, 0.0, 0.0, 0.0, 0.0]}]",
        ]),
    )
    .unwrap();
    assert_eq!(sc.mission.seed, 7);
    assert_eq!(sc.sensors.position_sigma_m, 1.5);
    assert_eq!(sc.rta.set, "inspection-1v1");
    assert_eq!(sc.rta.params["speed_limit"]["v0_mps"], 0.3);
    assert_eq!(sc.initial.deputy[0].id, 2);
    // Everything else is the default.
    let mut d = Scenario::default();
    d.mission.seed = 7;
    assert_eq!(
        Scenario::load_with(None, &sets(&["mission.seed=7"])).unwrap(),
        d
    );
    for (set, expect) in [
        ("mission.sed=7", "sed"),
        ("mision.seed=7", "mision"),
        ("mission.dt_s=-1", "mission.dt_s"),
        ("seed=7", "section and a field"),
        ("mission.seed", "SECTION.KEY=VALUE"),
        ("mission.seed.x=1", "mission.seed"),
        ("mission.seed=\"seven\"", "seed"),
        // A time the deputy turns into a Duration: bounded, never a panic.
        ("agents.plant_lost_exit_s=0", "agents.plant_lost_exit_s"),
        ("agents.plant_lost_exit_s=1e300", "agents.plant_lost_exit_s"),
        ("clock.join_timeout_s=1e300", "clock.join_timeout_s"),
        ("links.heartbeat_period_s=0", "links.heartbeat_period_s"),
        ("links.degraded_after_s=0.1", "links.degraded_after_s"),
        ("links.lost_after_s=0.5", "links.lost_after_s"),
        ("links.degraded_loss=1", "links.degraded_loss"),
        ("links.command_resend_s=0", "links.command_resend_s"),
    ] {
        let e = Scenario::load_with(None, &sets(&[set]))
            .unwrap_err()
            .to_string();
        assert!(e.contains(expect), "{set}: {e}");
    }
}

#[test]
fn unknown_keys_are_rejected_with_their_name() {
    let e = Scenario::from_toml("[mission]\nsed = 3\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("sed"), "{e}");
    let e = Scenario::from_toml("[mision]\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("mision"), "{e}");
}

#[test]
fn out_of_range_values_name_the_field() {
    for (text, field) in [
        ("[mission]\ndt_s = -1.0\n", "mission.dt_s"),
        (
            "[mission]\ncoverage_target = 1.5\n",
            "mission.coverage_target",
        ),
        ("[guidance]\nhop_time_s = 3059.0\n", "guidance.hop_time_s"),
        (
            "[initial]\nradius_min_m = 80.0\nradius_max_m = 50.0\n",
            "initial.radius_max_m",
        ),
        ("[clock]\nfactor = 0.0\n", "clock.factor"),
        ("[clock]\nlockstep_pace = -2.0\n", "clock.lockstep_pace"),
        ("[inspection]\nfov_deg = 200.0\n", "inspection.fov_deg"),
        (
            "[deputy]\nthrust_latency_ticks = 11\n",
            "deputy.thrust_latency_ticks",
        ),
    ] {
        let e = Scenario::from_toml(text, "x.toml").unwrap_err().to_string();
        assert!(e.contains(field), "{text}: {e}");
    }
    let e = Scenario::from_toml("[chief]\ntumble = \"wobbly\"\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("wobbly") || e.contains("tumble"), "{e}");
}

#[test]
fn differences_name_every_field_that_differs() {
    let a = Scenario::default();
    assert!(a.differences(&a.clone()).is_empty());
    let mut b = a.clone();
    b.mission.seed = 99;
    b.sensors.position_sigma_m = 0.5;
    let d = a.differences(&b);
    assert_eq!(d.len(), 2, "{d:?}");
    assert!(
        d.iter()
            .any(|x| x.starts_with("mission.seed: deputy ") && x.ends_with("server 99")),
        "{d:?}"
    );
    assert!(
        d.iter().any(|x| x.starts_with("sensors.position_sigma_m:")),
        "{d:?}"
    );
}

#[test]
fn a_fault_plan_parses_and_a_bad_fault_names_its_entry() {
    let sc = Scenario::from_toml(
        "[[faults]]\ntarget = \"crosslink:1-2\"\nkind = \"black-hole\"\nat_s = 100.0\nfor_s = 50.0\n[[faults]]\ntarget = \"deputy:2\"\nkind = \"stop\"\nat_s = 300.0\nfor_s = 10.0\n",
        "t",
    )
    .unwrap();
    assert_eq!(sc.faults.len(), 2);
    let e = Scenario::from_toml(
        "[[faults]]\ntarget = \"ground:1\"\nkind = \"kill\"\nat_s = 1.0\n",
        "t",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("faults[0]") && e.contains("process target"),
        "{e}"
    );
    let e = Scenario::from_toml(
        "[[faults]]\ntarget = \"moon\"\nkind = \"kill\"\nat_s = 1.0\n",
        "t",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("unknown fault target"), "{e}");
}

#[test]
fn the_docking_preset_flies_one_deputy_under_the_docking_set_and_refuses_what_cannot_dock() {
    let s = Task::Docking.preset(&[]).unwrap();
    assert_eq!(s.mission.task, Task::Docking);
    assert_eq!(
        (s.agents.count, s.agents.policy.as_str(), s.rta.set.as_str()),
        (1, "docking", "docking")
    );
    assert_eq!(s.mission.max_time_s, 2000.0);
    assert_eq!(
        (
            s.initial.radius_min_m,
            s.initial.radius_max_m,
            s.initial.speed_max_mps
        ),
        (100.0, 150.0, 0.8)
    );
    // Everything else is the default scenario's.
    let mut d = Scenario::default();
    d.mission.task = Task::Docking;
    let differ = s.differences(&d);
    assert_eq!(differ.len(), 8, "{differ:?}");
    // `--set` applies over the preset; the inspection preset is the default.
    let seven = Task::Docking
        .preset(&["mission.seed=7".to_string()])
        .unwrap();
    assert_eq!(seven.mission.seed, 7);
    assert_eq!(Task::Inspection.preset(&[]).unwrap(), Scenario::default());
    let refused = |sets: &[&str], field: &str, says: &str| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let e = Task::Docking.preset(&sets).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains(says), "{e}");
    };
    refused(&["rta.set=multi"], "rta.set", "crash radius");
    refused(&["agents.count=2"], "agents.count", "one port");
    refused(
        &["agents.controller=baseline"],
        "agents.controller",
        "inspection controllers",
    );
    // The docking set never flies an inspection (it has no chief barrier).
    let e = Scenario::load_with(None, &["rta.set=docking".to_string()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no chief barrier"), "{e}");
}
