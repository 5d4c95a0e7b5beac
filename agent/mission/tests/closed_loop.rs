//! In-process closed-loop checks of the baseline controller on the real
//! world models (no zenoh).

use halo_mission::fly;
use halo_physics::inspection::CameraPointing;
use halo_proto::ControllerKind;
use halo_world::Scenario;

/// The default scenario flown by the classical baseline.
fn baseline() -> Scenario {
    let mut sc = Scenario::default();
    sc.agents.controller = ControllerKind::Baseline;
    sc
}

#[test]
fn baseline_inspects_the_chief_in_the_default_scenario() {
    let sc = baseline();
    let run = fly(&sc).unwrap();
    eprintln!(
        "coverage {} at t={} s, collisions {}",
        run.coverage_fraction, run.sim_time_s, run.collisions
    );
    for a in &run.agents {
        eprintln!("  deputy {}: dv {:.3} m/s, points {}, min chief {:.1} m, min deputy {:?}, rate exceedances {}", a.id, a.delta_v_mps, a.points_inspected, a.min_chief_distance_m, a.min_deputy_distance_m, a.body_rate_exceedances);
    }
    assert!(
        run.coverage_fraction >= sc.mission.coverage_target,
        "coverage {}",
        run.coverage_fraction
    );
    assert_eq!(run.collisions, 0);
}

#[test]
fn baseline_with_chief_pointing_camera() {
    let mut sc = baseline();
    sc.inspection.camera = CameraPointing::ChiefPointing;
    let run = fly(&sc).unwrap();
    eprintln!(
        "coverage {} at t={} s",
        run.coverage_fraction, run.sim_time_s
    );
    assert!(run.coverage_fraction >= sc.mission.coverage_target);
}

#[test]
fn baseline_across_seeds_and_tumble_modes() {
    use halo_physics::chief::TumbleMode::*;
    let mut worst = 1.0f64;
    let mut collisions = 0;
    for tumble in [StaticHill, StaticInertial, Spin, Stable, Chaotic] {
        for seed in 1..=6 {
            let mut sc = baseline();
            sc.mission.seed = seed;
            sc.chief.tumble = tumble;
            let run = fly(&sc).unwrap();
            let dv: f64 = run.agents.iter().map(|a| a.delta_v_mps).sum();
            eprintln!(
                "{tumble:?} seed {seed}: coverage {:.2} t {} dv {dv:.2} collisions {}",
                run.coverage_fraction, run.sim_time_s, run.collisions
            );
            if tumble == StaticInertial {
                // Chief and sun both fixed inertially: the same hemisphere is
                // lit for the whole mission, so half the points is the
                // physical maximum.
                assert!(
                    run.coverage_fraction >= 0.48,
                    "{tumble:?} seed {seed}: {}",
                    run.coverage_fraction
                );
            } else {
                worst = worst.min(run.coverage_fraction);
            }
            collisions += run.collisions;
        }
    }
    assert!(worst >= 0.99, "worst coverage {worst}");
    assert_eq!(collisions, 0);
}

#[test]
fn sensor_noise_costs_the_baseline_fleet_under_half_again() {
    // Issue 12's target: with 1 m / 2 cm/s noise on the own state and on
    // neighbours, the fleet's Δv stays within 1.5× of its noise-free figure
    // at the same coverage.
    // * Seed 1 was 11.42 against 6.16 m/s (1.85×): two deputies, each
    //   finding itself the nearer on its noisy estimates, picked the same
    //   viewpoint on the same tick and fought over it for the rest of the
    //   mission. Now the later claim (the higher id on a tie) yields.
    // * Seed 5 was 4.38 against 2.76 m/s (1.59×): noise changed one pick,
    //   and the hop after it crossed the sun keep-out cone; the RTA bent it
    //   every tick toward the chief and the speed limit, and the baseline
    //   re-solved it every tick. Now the baseline's candidates keep the
    //   whole transfer out of the cone (when some hop does).
    // Each fails without its fix: seed 1 gives 11.42 m/s noisy without the
    // yield rule, seed 5 4.38 m/s without the path check.
    for seed in [1, 5] {
        let fleet = |sigma_r: f64, sigma_v: f64| {
            let mut sc = baseline();
            sc.mission.seed = seed;
            sc.sensors.position_sigma_m = sigma_r;
            sc.sensors.velocity_sigma_mps = sigma_v;
            sc.sensors.neighbor_position_sigma_m = sigma_r;
            sc.sensors.neighbor_velocity_sigma_mps = sigma_v;
            let run = fly(&sc).unwrap();
            assert!(run.coverage_fraction >= sc.mission.coverage_target);
            assert_eq!(run.collisions, 0);
            run.agents.iter().map(|a| a.delta_v_mps).sum::<f64>()
        };
        let (exact, noisy) = (fleet(0.0, 0.0), fleet(1.0, 0.02));
        eprintln!("baseline seed {seed}: fleet Δv {exact:.2} m/s, noisy {noisy:.2}");
        assert!(noisy <= 1.5 * exact, "seed {seed}: {noisy} vs {exact}");
    }
}

#[test]
fn a_tick_of_thrust_latency_costs_the_velocity_controllers_almost_nothing() {
    // The baseline's transfers and NMT's trim correct toward a velocity:
    // with one tick of thrust latency, choosing from the state as sensed
    // they commanded the same correction again until the first landed,
    // overshot, and spent the whole 20 m/s budget each (seed 1: fleet
    // 57.8 m/s baseline, 52.2 m/s NMT, against 6.2 and 4.6). Choosing from
    // the state predicted over the command in flight, they fly as without.
    for kind in [ControllerKind::Baseline, ControllerKind::Nmt] {
        let fleet = |latency: u32| {
            let mut sc = baseline();
            sc.agents.controller = kind;
            sc.mission.seed = 1;
            sc.deputy.thrust_latency_ticks = latency;
            let run = fly(&sc).unwrap();
            assert!(run.coverage_fraction >= sc.mission.coverage_target);
            assert_eq!(run.collisions, 0);
            run.agents.iter().map(|a| a.delta_v_mps).sum::<f64>()
        };
        let (now, late) = (fleet(0), fleet(1));
        eprintln!("{kind:?}: fleet Δv {now:.2} m/s, with one tick of latency {late:.2}");
        assert!(late <= 1.1 * now, "{kind:?}: {late} vs {now}");
    }
}
