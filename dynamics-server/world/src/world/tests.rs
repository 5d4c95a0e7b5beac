//! The world against closed forms and its bookkeeping rules.

use super::*;
use crate::scenario::ClockMode;
use halo_physics::cwh::free_drift;

fn scenario() -> Scenario {
    let mut s = Scenario::default();
    s.clock.mode = ClockMode::Lockstep;
    s
}

#[test]
fn free_drift_world_matches_closed_form() {
    let mut w = World::new(scenario());
    w.join(DeputyId(1)).unwrap();
    let x0 = w.deputy(DeputyId(1)).unwrap().x_hill;
    for _ in 0..6118 {
        w.step(&BTreeMap::new());
    }
    let x = w.deputy(DeputyId(1)).unwrap().x_hill;
    let closed = free_drift(w.n, &x0, 6118.0);
    assert!((x - closed).fixed_rows::<3>(0).norm() < 1e-6);
}

#[test]
fn thrust_is_saturated_and_delta_v_counted() {
    let mut w = World::new(scenario());
    w.join(DeputyId(1)).unwrap();
    let a = w.saturate(DeputyId(1), [5.0, -0.5, f64::NAN], [1.0, 0.0, 0.0]);
    assert_eq!(a.thrust_hill_n, Vector3::new(1.0, -0.5, 0.0));
    assert_eq!(a.torque_body_nm[0], 1e-3);
    let mut act = BTreeMap::new();
    act.insert(DeputyId(1), a);
    w.step(&act);
    // ‖u‖₁/m·dt = 1.5/12; propellant 1.5 N·s/(220 s · g0).
    let d = w.deputy(DeputyId(1)).unwrap();
    assert!((d.delta_v_mps - 1.5 / 12.0).abs() < 1e-15);
    assert!((d.fuel_used_kg - 1.5 / (220.0 * 9.80665)).abs() < 1e-15);
}

#[test]
fn same_seed_same_initial_states_regardless_of_join_order() {
    let mut a = World::new(scenario());
    a.join(DeputyId(1)).unwrap();
    a.join(DeputyId(2)).unwrap();
    let mut b = World::new(scenario());
    b.join(DeputyId(2)).unwrap();
    b.join(DeputyId(1)).unwrap();
    for id in [DeputyId(1), DeputyId(2)] {
        assert_eq!(
            a.deputy(id).unwrap().initial_state,
            b.deputy(id).unwrap().initial_state
        );
    }
    assert_ne!(
        a.deputy(DeputyId(1)).unwrap().initial_state,
        a.deputy(DeputyId(2)).unwrap().initial_state
    );
}

#[test]
fn collisions_are_recorded_once_per_entry_with_time() {
    let mut s = scenario();
    s.initial.deputy.push(crate::scenario::InitialDeputy {
        id: 1,
        state: [30.0, 0.0, 0.0, -1.0, 0.0, 0.0],
    });
    let mut w = World::new(s);
    w.join(DeputyId(1)).unwrap();
    for _ in 0..40 {
        w.step(&BTreeMap::new());
    }
    assert_eq!(w.collisions, 1, "{:?}", w.events);
    assert_eq!(w.deputy(DeputyId(1)).unwrap().keep_out_entries, 1);
    assert!(w
        .events
        .iter()
        .any(|e| e.kind == EventKind::KeepOutEntry && e.t_s > 14.0 && e.t_s <= 17.0));
    let ev = w
        .events
        .iter()
        .find(|e| e.kind == EventKind::ChiefCollision)
        .unwrap();
    assert!(ev.t_s > 15.0 && ev.t_s < 25.0, "{ev:?}");
    assert!(w.deputy(DeputyId(1)).unwrap().min_chief_distance_m < 1.0);
}

#[test]
fn lost_deputies_keep_drifting_and_can_rejoin() {
    let mut w = World::new(scenario());
    w.join(DeputyId(1)).unwrap();
    assert!(w.join(DeputyId(1)).is_err());
    w.lose(DeputyId(1));
    let x0 = w.deputy(DeputyId(1)).unwrap().x_hill;
    w.step(&BTreeMap::new());
    assert_ne!(w.deputy(DeputyId(1)).unwrap().x_hill, x0);
    assert!(w.live_ids().is_empty());
    w.join(DeputyId(1)).unwrap();
    assert_eq!(w.live_ids(), vec![DeputyId(1)]);
}

#[test]
fn j2_world_stays_close_to_cwh_for_one_orbit() {
    let mut s = scenario();
    s.dynamics.model = TranslationModel::J2;
    s.initial.deputy.push(crate::scenario::InitialDeputy {
        id: 1,
        state: [0.0, 100.0, 0.0, 0.05135, 0.0, 0.0],
    });
    let mut w = World::new(s);
    w.join(DeputyId(1)).unwrap();
    let x0 = w.deputy(DeputyId(1)).unwrap().x_hill;
    for _ in 0..6118 {
        w.step(&BTreeMap::new());
    }
    let x = w.deputy(DeputyId(1)).unwrap().x_hill;
    let err = (x - free_drift(w.n, &x0, 6118.0)).fixed_rows::<3>(0).norm();
    assert!(err < 10.0, "{err}");
}

#[test]
fn chief_pointing_camera_sees_lit_points() {
    let mut s = scenario();
    s.inspection.camera = CameraPointing::ChiefPointing;
    s.sun.theta0_rad = Some(0.0);
    s.initial.deputy.push(crate::scenario::InitialDeputy {
        id: 1,
        state: [60.0, 0.0, 0.0, 0.0, -2.0 * 0.001027 * 60.0, 0.0],
    });
    let mut w = World::new(s);
    w.join(DeputyId(1)).unwrap();
    w.step(&BTreeMap::new());
    let seen = w.deputy(DeputyId(1)).unwrap().points_inspected;
    assert!(seen > 10, "{seen}");
    assert_eq!(
        w.sensors(DeputyId(1)).unwrap().new_points.len() as u32,
        seen
    );
}

#[test]
fn breaches_are_counted_on_the_true_state_once_per_entry() {
    // A deputy 40 m out flying full thrust at the chief, through it and out
    // the other side, with a 1 m/s budget: one crash-radius entry, one
    // chief collision (swept: the pass is faster than a sample), one
    // budget crossing, and speed-limit ticks near the chief.
    let mut sc = scenario();
    sc.rta.fuel_budget_mps = 1.0;
    sc.initial.deputy.push(crate::scenario::InitialDeputy {
        id: 1,
        state: [40.0, 0.0, 0.0, -3.0, 0.0, 0.0],
    });
    let mut w = World::new(sc);
    w.join(DeputyId(1)).unwrap();
    let push = Actuation {
        thrust_hill_n: Vector3::new(-1.0, 0.0, 0.0),
        ..Default::default()
    };
    for _ in 0..40 {
        w.step(&[(DeputyId(1), push)].into());
    }
    let b = w.deputy(DeputyId(1)).unwrap().breaches;
    assert_eq!(
        (b.chief_collision, b.keep_out, b.fuel_budget),
        (1, 1, 1),
        "{b:?}"
    );
    assert!(b.speed_limit > 0);
    assert_eq!(b.hard(), 3);
    assert_eq!(w.breaches, b, "one deputy: the fleet total is its own");
    assert!(w
        .events
        .iter()
        .any(|e| e.kind == EventKind::FuelBudgetExceeded));
}

#[test]
fn thrust_acts_thrust_latency_ticks_late_and_nothing_is_lost() {
    // Latency 2: a pulse commanded at tick 0 acts over tick 2 (zero
    // before), and the Δv counted is the pulse's, once.
    let mut sc = scenario();
    sc.deputy.thrust_latency_ticks = 2;
    let mut w = World::new(sc.clone());
    let mut twin = World::new(scenario());
    for x in [&mut w, &mut twin] {
        x.join(DeputyId(1)).unwrap();
    }
    let pulse = |w: &World| {
        let mut act = BTreeMap::new();
        act.insert(
            DeputyId(1),
            w.saturate(DeputyId(1), [1.0, 0.0, 0.0], [0.0; 3]),
        );
        act
    };
    let p = pulse(&w);
    w.step(&p);
    w.step(&BTreeMap::new());
    assert_eq!(w.deputy(DeputyId(1)).unwrap().delta_v_mps, 0.0);
    // Twin: the same pulse two ticks later, no latency.
    twin.step(&BTreeMap::new());
    twin.step(&BTreeMap::new());
    w.step(&BTreeMap::new());
    let p = pulse(&twin);
    twin.step(&p);
    let (a, b) = (
        w.deputy(DeputyId(1)).unwrap(),
        twin.deputy(DeputyId(1)).unwrap(),
    );
    assert!((a.delta_v_mps - 1.0 / 12.0).abs() < 1e-15);
    assert_eq!(a.x_hill, b.x_hill);
}

fn docking_world(x: [f64; 6]) -> World {
    let mut sc = crate::scenario::Task::Docking.preset(&[]).unwrap();
    sc.initial.deputy = vec![crate::scenario::InitialDeputy { id: 1, state: x }];
    let mut w = World::new(sc);
    w.join(DeputyId(1)).unwrap();
    w
}

#[test]
fn a_docking_approach_ends_at_the_port_docked_or_crashed_and_then_stays_put() {
    use halo_physics::docking::DockingOutcome;
    // 0.6 m out on y, closing at 0.15 m/s: at the port within the step, under 0.2 m/s.
    let mut w = docking_world([0.0, 0.6, 0.0, 0.0, -0.15, 0.0]);
    assert!(!w.docking_over());
    w.step(&BTreeMap::new());
    let d = w.deputy(DeputyId(1)).unwrap();
    let a = d.approach.unwrap();
    assert_eq!(a.outcome, DockingOutcome::Docked);
    assert_eq!(a.ended_at_s, Some(1.0));
    assert!(a.arrival_speed_mps.unwrap() < 0.2);
    assert_eq!(w.breaches.hard(), 0);
    assert!(w.docking_over());
    assert!(w.events.iter().any(|e| e.kind == EventKind::Docked));
    // Docked: at rest where it touched, and its thrusters fire no more.
    let at = d.x_hill;
    assert_eq!(at.fixed_rows::<3>(3).norm(), 0.0);
    let push = w.saturate(DeputyId(1), [1.0, 1.0, 1.0], [0.0; 3]);
    w.step(&[(DeputyId(1), push)].into());
    let d = w.deputy(DeputyId(1)).unwrap();
    assert_eq!((d.x_hill, d.delta_v_mps), (at, 0.0));
    // Closing at 0.3 m/s: a crash, a hard breach (and not a chief collision).
    let mut w = docking_world([0.0, 0.6, 0.0, 0.0, -0.3, 0.0]);
    w.step(&BTreeMap::new());
    let a = w.deputy(DeputyId(1)).unwrap().approach.unwrap();
    assert_eq!(a.outcome, DockingOutcome::Crash);
    assert_eq!(
        (w.breaches.docking_crash, w.breaches.chief_collision),
        (1, 0)
    );
    assert_eq!(w.breaches.hard(), 1);
    // It started above the limit and never got under it: braking, not breaches.
    assert_eq!((a.initial_excess_ticks, w.breaches.speed_limit), (1, 0));
    // A pass through the port between two samples is caught by the sweep.
    let mut w = docking_world([0.0, 0.15, 5.0, 0.0, 0.0, -10.0]);
    w.step(&BTreeMap::new());
    let a = w.deputy(DeputyId(1)).unwrap().approach.unwrap();
    assert_eq!(a.outcome, DockingOutcome::Crash);
}

#[test]
fn the_docking_speed_limit_counts_breaches_only_once_the_deputy_was_under_it() {
    // 120 m out along y, at rest: under the limit from the start.
    let mut w = docking_world([0.0, 120.0, 0.0, 0.0, 0.0, 0.0]);
    let limit = halo_physics::docking::speed_limit_mps(120.0);
    // Full thrust toward the chief until well above the limit.
    let push = w.saturate(DeputyId(1), [0.0, -1.0, 0.0], [0.0; 3]);
    let ticks = (limit / (1.0 / 12.0)).ceil() as u64 + 2;
    for _ in 0..ticks {
        w.step(&[(DeputyId(1), push)].into());
    }
    let d = w.deputy(DeputyId(1)).unwrap();
    let a = d.approach.unwrap();
    assert_eq!(a.initial_excess_ticks, 0);
    assert!(d.breaches.speed_limit >= 2, "{:?}", d.breaches);
    assert!(a.max_excess_mps > 0.0);
    // Inspection's crash radius is not a docking breach.
    assert_eq!(w.breaches.keep_out, 0);
}

#[test]
fn a_docking_approach_that_leaves_the_bounds_ends_at_the_first_sample_beyond_them() {
    use halo_physics::docking::DockingOutcome;
    // 999.5 m out along y, leaving at 1 m/s: beyond 1000 m after one step.
    let mut w = docking_world([0.0, 999.5, 0.0, 0.0, 1.0, 0.0]);
    w.step(&BTreeMap::new());
    let a = w.deputy(DeputyId(1)).unwrap().approach.unwrap();
    assert_eq!(
        (a.outcome, a.ended_at_s),
        (DockingOutcome::OutOfBounds, Some(1.0))
    );
    assert_eq!(w.breaches.hard(), 0);
    assert!(w.docking_over());
}
