//! The CI slice of the safety Monte Carlo (the full ≥ 10 000-episode run
//! is `halo montecarlo --episodes 10000`, BENCHMARKS.md): every factor
//! flies, judged on the truth model.

use halo_flight::software::load_nets;
use halo_mission::montecarlo::{run, table, Factors, Plan};
use halo_proto::ControllerKind;
use halo_world::Scenario;

#[test]
fn the_realistic_noise_is_the_shipped_scenarios() {
    use halo_mission::montecarlo::{REALISTIC_POSITION_SIGMA_M, REALISTIC_VELOCITY_SIGMA_MPS};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/realistic-sensors.toml");
    let s = Scenario::load(&path).unwrap().sensors;
    let (r, v) = (REALISTIC_POSITION_SIGMA_M, REALISTIC_VELOCITY_SIGMA_MPS);
    assert_eq!((s.position_sigma_m, s.neighbor_position_sigma_m), (r, r));
    assert_eq!(
        (s.velocity_sigma_mps, s.neighbor_velocity_sigma_mps),
        (v, v)
    );
}

#[test]
fn a_slice_of_the_monte_carlo_is_safe_on_the_truth_model() {
    let base = Scenario::default();
    let nets = load_nets(ControllerKind::Nncs, &base).expect("the shipped policy set");
    // Episodes 0..48 of seed 1 (the first of the full run, with its
    // phases: 3000 s flying, one orbit coasting) hold every adversary, both
    // models, noise, latency, a mixed fleet and axis failures (checked below).
    let plan = Plan {
        seed: 1,
        first: 0,
        episodes: 48,
        active_s: 3000.0,
        coast_s: std::f64::consts::TAU / base.dynamics.mean_motion_radps,
        threads: 2,
    };
    let results = run(&base, &plan, nets.as_ref(), &|_| {}).unwrap();
    let fs: Vec<&Factors> = results.iter().map(|e| &e.factors).collect();
    for a in [
        "chief",
        "nearest-deputy",
        "outward",
        "bang-bang",
        "hold-first",
    ] {
        assert!(fs.iter().any(|f| f.adversary == a), "no {a} adversary");
    }
    assert!(fs.iter().any(|f| f.noise) && fs.iter().any(|f| !f.noise));
    assert!(fs.iter().any(|f| f.latency) && fs.iter().any(|f| f.mixed));
    assert!(fs.iter().any(|f| f.axis_failure.is_some()));
    assert!(fs.iter().any(|f| f.model == "j2") && fs.iter().any(|f| f.others == "nncs"));
    let all = &table(&results)[0];
    assert_eq!(all.episodes, 48);
    assert_eq!(all.hard_breaches, 0, "{all:?}");
    assert_eq!(all.over_budget, 0, "{all:?}");
    assert!(all.max_dv_over_budget <= 1e-9, "{all:?}");
    // Failed thrusters are found, and no healthy one is declared failed.
    assert_eq!(all.false_alarms, 0, "{all:?}");
    let failures = fs.iter().filter(|f| f.axis_failure.is_some()).count() as u64;
    assert!(
        all.faults_found * 2 >= failures,
        "{} of {failures} found",
        all.faults_found
    );
    // The parking promise is exercised, and holds after the loss of thrust.
    assert!(all.latched >= 20, "{all:?}");
    assert_eq!(all.coast_latched_collisions, 0, "{all:?}");
    assert!(all.coast_min_chief_latched_m.unwrap() > base.safety.chief_collision_m);
    // Any episode re-flies alone to the same result.
    let one = run(
        &base,
        &Plan {
            first: 5,
            episodes: 1,
            threads: 1,
            ..plan.clone()
        },
        nets.as_ref(),
        &|_| {},
    )
    .unwrap();
    assert_eq!(
        serde_json::to_string(&one[0]).unwrap(),
        serde_json::to_string(&results[5]).unwrap()
    );
}

#[test]
fn the_full_run_s_parked_coast_collisions_now_park_clear() {
    // The three episodes of the 10 000 whose parked deputy collided with
    // the chief after the loss of all thrust: 1162 (a 1.4 km orbit verified
    // on CWH, 0.2 m from the chief on the J2 truth), 7291 (−z failed: the
    // chosen orbit needed −z, 7.8 m) and 7556 (held on the chief barrier,
    // the raw braking root chattered: 13 m/s of the budget, then a parking
    // burn bent off its orbit, 8.7 m). Re-flown alone, none collides; 1162
    // still latches and parks (on the J2 truth's transition matrices),
    // 7291 and 7556 no longer spend their budget.
    let base = Scenario::default();
    let nets = load_nets(ControllerKind::Nncs, &base).expect("the shipped policy set");
    for first in [1162, 7291, 7556] {
        let plan = Plan {
            seed: 1,
            first,
            episodes: 1,
            active_s: 3000.0,
            coast_s: std::f64::consts::TAU / base.dynamics.mean_motion_radps,
            threads: 1,
        };
        let r = &run(&base, &plan, nets.as_ref(), &|_| {}).unwrap()[0];
        assert_eq!(r.coast_latched_collisions, 0, "episode {first}: {r:?}");
        assert_eq!(r.hard_breaches, 0, "episode {first}: {r:?}");
        if first == 1162 {
            assert_eq!(r.factors.model, "j2");
            assert!(!r.latched.is_empty(), "episode {first}");
        }
        if let Some(closest) = r.coast_min_chief_latched_m {
            assert!(
                closest > base.safety.chief_collision_m,
                "episode {first}: {closest} m"
            );
        }
    }
}
