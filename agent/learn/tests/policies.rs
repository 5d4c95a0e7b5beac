//! The shipped policies (models/) load, fly, and are refused when their
//! spec does not match this build.

use halo_flight::policy::planner::Nets;
use halo_flight::policy::{self, Policy, PolicyError};
use halo_flight::software::{FlightSoftware, SetupError};
use halo_learn::docking::{docking_episode, docking_spec, DockingConfig, DockingOutcome};
use halo_learn::eval::{episode, Task};
use halo_proto::{ControllerKind, DeputyId};
use halo_world::scenario::Scenario;

#[test]
fn shipped_inspection_policies_fly_short_missions_safely_to_full_coverage() {
    for name in ["balanced", "fuel-saver", "fast"] {
        let nets: policy::PolicySet = Nets::load(name)
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .into();
        let mut base = Scenario::default();
        base.agents.controller = ControllerKind::Nncs;
        for seed in [101, 102] {
            let sc = Task::InspectionMulti.scenario(&base, seed, None, None);
            let o = episode(&sc, Some(&nets)).unwrap();
            eprintln!("{name} seed {seed}: {o:?}");
            assert!(o.coverage >= 0.99, "{name} seed {seed}: {o:?}");
            assert_eq!(o.violations, 0, "{name} seed {seed}: {o:?}");
            assert!(o.success, "{name} seed {seed}: {o:?}");
        }
        // The planners trained on 1-, 2- and 3-deputy missions: one deputy alone succeeds too.
        let sc = Task::Inspection.scenario(&base, 103, None, None);
        assert_eq!(sc.agents.count, 1);
        let o = episode(&sc, Some(&nets)).unwrap();
        eprintln!("{name} alone: {o:?}");
        assert!(o.success && o.violations == 0, "{name} alone: {o:?}");
    }
}

#[test]
fn shipped_docking_policy_docks_within_the_speed_limit() {
    let p = Policy::load(&policy::resolve("docking").unwrap()).unwrap();
    let net = p.network("docking", &docking_spec()).unwrap();
    let mut total_dv = 0.0;
    for seed in 0..5 {
        let r = docking_episode(net, 10_000 + seed, &DockingConfig::default()).unwrap();
        let (outcome, dv, t, violations) = (r.outcome, r.delta_v_mps, r.t_s, r.violations);
        eprintln!("seed {seed}: {outcome:?} Δv {dv:.3} m/s in {t} s, {violations} violations");
        assert_eq!(outcome, DockingOutcome::Docked, "seed {seed}");
        assert_eq!(violations, 0, "seed {seed}");
        total_dv += dv;
    }
    // The mean beats the published PPO docking Δv (13.1 m/s); single
    // episodes can chatter (BENCHMARKS.md gives the worst of 100).
    assert!(total_dv / 5.0 < 13.1, "mean Δv {}", total_dv / 5.0);
    // The held-out episodes that grazed the speed limit before the RTA had
    // its sampled-data guard (by up to 8.7 mm/s) keep it now.
    for seed in [1037, 1039, 1059] {
        let r = docking_episode(net, seed, &DockingConfig::default()).unwrap();
        assert_eq!(r.outcome, DockingOutcome::Docked, "seed {seed}");
        assert_eq!((r.violations, r.max_violation_mps), (0, 0.0), "seed {seed}");
    }
}

#[test]
fn a_policy_with_another_observation_spec_is_refused_with_the_field_named() {
    let src = policy::resolve("balanced").unwrap();
    let dir = std::env::temp_dir().join(format!("halo-wrong-spec-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in [policy::MANIFEST_FILE, policy::WEIGHTS_FILE] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    // Same weights, but the manifest says the NNCS was trained on another observation.
    let mut m = Policy::read_manifest(&dir).unwrap();
    m.networks.get_mut("nncs").unwrap().spec.obs = "nncs-v0".into();
    std::fs::write(
        dir.join(policy::MANIFEST_FILE),
        serde_json::to_string_pretty(&m).unwrap(),
    )
    .unwrap();
    let mut sc = Scenario::default();
    sc.agents.policy = dir.to_string_lossy().into_owned();
    let e = FlightSoftware::new(DeputyId(1), ControllerKind::Nncs, &sc).unwrap_err();
    match &e {
        SetupError::Policy(PolicyError::SpecMismatch { field, .. }) => {
            assert_eq!(*field, "observation")
        }
        other => panic!("{other:?}"),
    }
    let msg = e.to_string();
    assert!(msg.contains("nncs-v0") && msg.contains("nncs-v1"), "{msg}");
    // A mission step other than the policy's is refused too.
    let mut sc = Scenario::default();
    sc.mission.dt_s = 0.5;
    let e = FlightSoftware::new(DeputyId(1), ControllerKind::Nncs, &sc).unwrap_err();
    assert!(matches!(e, SetupError::StepMismatch { .. }), "{e}");
    // An unknown name says where it looked.
    sc.agents.policy = "no-such-policy".into();
    sc.mission.dt_s = 1.0;
    let e = FlightSoftware::new(DeputyId(1), ControllerKind::Nncs, &sc).unwrap_err();
    assert!(e.to_string().contains("no policy"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A mission flown to its time limit (`halo eval --until time`) records
/// its milestones in order (`halo_learn::metrics`).
#[test]
fn an_episode_flown_to_the_time_limit_records_its_milestones_in_order() {
    let mut sc = Scenario::default();
    sc.agents.count = 3;
    sc.agents.controller = ControllerKind::Baseline;
    sc.mission.max_time_s = 5000.0;
    sc.mission.end_on_coverage = false;
    let o = episode(&sc, None).unwrap();
    let m = &o.milestones;
    assert_eq!(o.sim_time_s, 5000.0, "flown to the limit");
    let (t95, t99) = (m.time_to_95_s.unwrap(), m.time_to_99_s.unwrap());
    assert!(t95 <= t99 && t99 <= 5000.0, "{m:?}");
    let (d95, d99) = (m.delta_v_to_95_mps.unwrap(), m.delta_v_to_99_mps.unwrap());
    assert!(
        0.0 < d95 && d95 <= d99 && d99 <= o.delta_v_mps,
        "{m:?} {}",
        o.delta_v_mps
    );
    let c = &m.coverage_at;
    assert!(
        c[0].unwrap() <= c[1].unwrap() && c[1].unwrap() <= c[2].unwrap(),
        "{c:?}"
    );
    assert_eq!(c[3], None, "the mission ended before 6000 s");
    let per: f64 = o.delta_v_per_deputy_mps.iter().sum();
    assert!((per - o.delta_v_mps).abs() < 1e-12);
}

/// The docking policy flown as a mission (the world, the flight software
/// and the `docking` RTA set of `halo up --task docking`, in f64) flies
/// exactly the episode it flies in its training environment.
#[test]
fn a_docking_mission_flies_the_training_environments_episode_to_the_bit() {
    use halo_flight::policy::PolicySet;
    use halo_learn::docking::{DockingEnv, DOCKING_OBS_LEN};
    use halo_learn::ppo::DiscreteEnv;
    use halo_world::scenario::{InitialDeputy, NncsPrecision, Task as MissionTask};
    let p = Policy::load(&policy::resolve("docking").unwrap()).unwrap();
    let net = p.network("docking", &docking_spec()).unwrap();
    let set = PolicySet::load("docking").unwrap();
    for seed in 1000..1010 {
        let r = docking_episode(net, seed, &DockingConfig::default()).unwrap();
        let mut env = DockingEnv::new(DockingConfig::default()).unwrap();
        let mut obs = [0.0; DOCKING_OBS_LEN];
        env.reset(seed, &mut obs);
        let x0 = env.state();
        let mut sc = MissionTask::Docking.preset(&[]).unwrap();
        sc.initial.deputy = vec![InitialDeputy {
            id: 1,
            state: [x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]],
        }];
        sc.guidance.nncs_precision = NncsPrecision::F64;
        let run = halo_mission::fly_with(&sc, Some(&set)).unwrap();
        let a = &run.agents[0];
        let ap = a.approach.expect("a docking mission reports the approach");
        eprintln!(
            "seed {seed}: env {:?} {} s {} m/s, mission {:?} {:?} s {} m/s",
            r.outcome, r.t_s, r.delta_v_mps, ap.outcome, ap.ended_at_s, a.delta_v_mps
        );
        assert_eq!(ap.outcome, r.outcome, "seed {seed}");
        assert_eq!(ap.ended_at_s, Some(r.t_s), "seed {seed}");
        assert_eq!(a.delta_v_mps, r.delta_v_mps, "seed {seed}");
        assert_eq!(a.breaches.speed_limit, r.violations as u64, "seed {seed}");
        assert_eq!(
            ap.initial_excess_ticks, r.initial_excess_steps as u64,
            "seed {seed}"
        );
        assert_eq!(
            run.rta[0].interventions, r.interventions as u64,
            "seed {seed}"
        );
        assert_eq!(
            run.end_reason,
            Some(halo_proto::sim::EndReason::DockingOver)
        );
    }
}
