//! The filter against hand-derived cases and closed forms.

use super::*;
use crate::backup::braking;
use crate::barrier::test_support::{model, state};

#[test]
fn safe_commands_pass_through_untouched() {
    let mut rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
    let s = state([60.0, 0.0, 0.0], [0.0, -0.1233, 0.0]);
    let d = rta.filter(&s, &Vector3::new(0.01, 0.0, 0.0));
    assert!(!d.intervened);
    assert_eq!(d.path, Some(SolverPath::Pass));
    assert_eq!(d.u_act, [0.01, 0.0, 0.0]);
}

#[test]
fn thrust_at_the_chief_is_cut_and_explained() {
    let mut rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
    // 15 m out, closing at 0.6 m/s, commanding full thrust inward.
    let s = state([15.0, 0.0, 0.0], [-0.6, 0.0, 0.0]);
    let d = rta.filter(&s, &Vector3::new(-1.0, 0.0, 0.0)).clone();
    assert!(d.intervened);
    assert!(d.u_act[0] > -1.0 + 1e-3, "{:?}", d.u_act);
    assert!(
        d.binding.iter().any(|b| b.name == "chief_collision"
            || b.name == "passively_safe"
            || b.name == "speed_limit"),
        "{:?}",
        d.binding
    );
    assert!(d.solve_time_us > 0.0);
}

/// h of `name` at `s`.
fn h_of(rta: &mut Rta, s: &RtaState, name: &str) -> f64 {
    rta.evaluate(s)
        .into_iter()
        .find(|(n, _, _)| n == name)
        .map(|(_, h, _)| h)
        .unwrap()
}

fn fly(s: &RtaState, u: &[f64; 3]) -> RtaState {
    let m = model();
    let (r, v) = CwhStep::new(m.n, m.dt_s, m.mass_kg).step_rv(
        &s.r_hill_m,
        &s.v_hill_mps,
        &Vector3::from(*u),
    );
    state(r.into(), v.into())
}

#[test]
fn sampled_data_guard_keeps_the_speed_limit_under_thrust_across_the_velocity() {
    let m = model();
    let mut rta = Rta::new("docking", m, 1e9).unwrap();
    // 100 m out on +y, closing at 0.1 mm/s under the speed limit's barrier.
    let mut s = state([0.0, 100.0, 0.0], [0.0, 0.0, 0.0]);
    // h = A − √(‖v‖² + 1e-5) (smoothed norm), so A = h(v = 0) + √1e-5.
    let a = h_of(&mut rta, &s, "speed_limit") + 1e-5f64.sqrt();
    let speed = ((a - 1e-4).powi(2) - 1e-5).sqrt();
    s.v_hill_mps = Vector3::new(0.0, -speed, 0.0);
    assert!((h_of(&mut rta, &s, "speed_limit") - 1e-4).abs() < 1e-9);
    // Full thrust across the velocity: the continuous-time row has no
    // objection (∇ᵥh·u = 0), but held for 1 s it raises the speed by
    // ≈ (u/m·dt)²/(2‖v‖) ≈ 8.8 mm/s.
    let u_des = Vector3::new(1.0, 0.0, 0.0);
    let unguarded = h_of(&mut rta, &fly(&s, &[1.0, 0.0, 0.0]), "speed_limit");
    assert!(unguarded < -5e-3, "{unguarded}");
    let d = rta.filter(&s, &u_des).clone();
    let why = d.fallback.clone().unwrap_or_default();
    assert!(
        // Coasting would not do: closing at 0.4 m/s, the limit itself
        // shrinks by v1·‖v‖·dt ≈ 0.8 mm/s per step, more than h.
        why.contains("speed_limit: sampled-data guard") && why.contains("toward braking"),
        "{why}"
    );
    assert!(d.intervened);
    assert!(d.binding_names().contains(&"speed_limit".to_string()));
    let after = h_of(&mut rta, &fly(&s, &d.u_act), "speed_limit");
    assert!(after >= 0.0, "h after the guarded step: {after}");
    // The least blend: it keeps most of the command and lands on the boundary.
    assert!(d.u_act[0] > 0.3, "{:?}", d.u_act);
    assert!(after < 1e-3, "{after}");
    // Moving across the line of sight instead, the limit does not shrink:
    // coasting keeps it, and the guard blends toward coasting.
    let s2 = state([0.0, 100.0, 0.0], [speed, 0.0, 0.0]);
    let d = rta.filter(&s2, &Vector3::new(0.0, 0.0, 1.0)).clone();
    let why = d.fallback.clone().unwrap_or_default();
    assert!(why.contains("toward coasting"), "{why}");
    assert!(h_of(&mut rta, &fly(&s2, &d.u_act), "speed_limit") >= 0.0);
    // Closed form: ‖v + a·dt‖ − ‖v‖ ≈ (a·dt)²/(2‖v‖) ≤ h allows
    // u ≤ m·√(2‖v‖h)/dt = 12·√(0.8·1e-4) ≈ 0.107 N across the velocity.
    let u_max_cross = m.mass_kg * (2.0 * speed * 1e-4).sqrt() / m.dt_s;
    assert!(
        (d.u_act[2] - u_max_cross).abs() < 0.01 * u_max_cross,
        "{:?} against {u_max_cross}",
        d.u_act
    );
    // The prediction is the model's: the sun turns as the reference's sun model does.
    let theta0 = 0.7;
    s.sun_hill = halo_physics::sun::sun_hill(theta0, m.n, 0.0);
    rta.predict(&s, &Vector3::zeros());
    let sun1 = halo_physics::sun::sun_hill(theta0, m.n, m.dt_s);
    assert!((rta.pred.sun_hill - sun1).norm() < 1e-15);
}

#[test]
fn sampled_data_guard_leaves_commands_that_keep_every_barrier() {
    let mut rta = Rta::new("docking", model(), 1e9).unwrap();
    // Well under the limit: the same cross-track thrust passes untouched.
    let s = state([0.0, 100.0, 0.0], [0.0, -0.1, 0.0]);
    let d = rta.filter(&s, &Vector3::new(1.0, 0.0, 0.0));
    assert_eq!(d.path, Some(SolverPath::Pass));
    assert!(d.fallback.is_none() && !d.intervened);
    assert_eq!(d.u_act, [1.0, 0.0, 0.0]);
}

#[test]
fn infeasible_qp_falls_back_never_passes_the_command() {
    let mut rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
    // Inside the collision sphere at high closing speed: no thrust satisfies the hard barrier.
    let s = state([10.5, 0.0, 0.0], [-3.0, 0.0, 0.0]);
    let d = rta.filter(&s, &Vector3::new(-1.0, 0.0, 0.0)).clone();
    assert_eq!(d.path, Some(SolverPath::Backup));
    assert!(
        d.fallback
            .as_deref()
            .unwrap_or("")
            .starts_with("least-violation"),
        "{:?}",
        d.fallback
    );
    assert!(
        (d.u_act[0] - 1.0).abs() < 1e-6,
        "the backup pushes outward at full thrust: {:?}",
        d.u_act
    );
    // The braking backup itself also pushes outward.
    assert_eq!(braking(&s, &model())[0], 1.0);
}

#[test]
fn fuel_limit_latches_the_parking_orbit() {
    let mut rta = Rta::new("multi", model(), 20.0).unwrap();
    let mut s = state([60.0, 0.0, 0.0], [0.0, 0.05, 0.0]);
    s.delta_v_used_mps = 19.99;
    let d = rta.filter(&s, &Vector3::new(0.5, 0.5, 0.0)).clone();
    assert!(d
        .fallback
        .as_deref()
        .unwrap_or("")
        .starts_with("fuel_limit"));
    assert!(rta.fuel_latched());
    s.delta_v_used_mps = 0.0;
    let d = rta.filter(&s, &Vector3::zeros()).clone();
    assert!(d.fallback.is_some(), "the latch holds");
}

#[test]
fn a_requested_park_flies_the_parking_orbit_until_unparked_and_a_budget_latch_holds() {
    // 40 m along-track, 1.5 mm/s off a closed orbit (it would drift into
    // the chief): parked on request with most of the budget left, the
    // filter flies the parking backup whatever the primary asks, and the
    // coast clears the chief.
    let m = model();
    let cwh = halo_physics::cwh::CwhStep::new(m.n, m.dt_s, m.mass_kg);
    let mut s = state([0.0, 40.0, 0.0], [m.n * 20.0, 1.5e-3, 0.0]);
    assert!(coast_closest(&s) < 15.0);
    let mut rta = Rta::new("multi", m, 20.0).unwrap();
    rta.park();
    assert!(rta.fuel_latched() && rta.parked_on_request());
    for _ in 0..20 {
        let d = rta.filter(&s, &Vector3::new(0.0, -1.0, 0.0)).clone();
        assert!(
            d.fallback
                .as_deref()
                .unwrap_or("")
                .starts_with("fuel_limit"),
            "{:?}",
            d.fallback
        );
        let u = Vector3::from(d.u_act);
        s.delta_v_used_mps += u.abs().sum() / m.mass_kg * m.dt_s;
        (s.r_hill_m, s.v_hill_mps) = cwh.step_rv(&s.r_hill_m, &s.v_hill_mps, &u);
    }
    assert!(coast_closest(&s) > 17.0, "{}", coast_closest(&s));
    // Unparked, the primary flies again (filtered).
    assert!(rta.unpark());
    assert!(!rta.fuel_latched());
    let d = rta.filter(&s, &Vector3::new(0.0, 0.01, 0.0)).clone();
    assert!(d.fallback.is_none(), "{:?}", d.fallback);
    // A latch the budget forced is not lifted by unpark.
    let mut rta = Rta::new("multi", model(), 20.0).unwrap();
    let mut s = state([60.0, 0.0, 0.0], [0.0, 0.05, 0.0]);
    s.delta_v_used_mps = 19.99;
    rta.filter(&s, &Vector3::new(0.5, 0.5, 0.0));
    assert!(rta.fuel_latched());
    rta.park();
    assert!(!rta.parked_on_request());
    assert!(!rta.unpark());
    assert!(rta.fuel_latched());
}

#[test]
fn no_command_spends_more_than_the_budget_left() {
    let mut rta = Rta::new("multi", model(), 20.0).unwrap();
    let mut s = state([60.0, 0.0, 0.0], [0.0, 0.05, 0.0]);
    s.delta_v_used_mps = 19.999;
    let m = model();
    for u_des in [Vector3::new(1.0, 1.0, 1.0), Vector3::new(-1.0, 0.0, 0.0)] {
        let d = rta.filter(&s, &u_des).clone();
        let cost = Vector3::from(d.u_act).abs().sum() / m.mass_kg * m.dt_s;
        assert!(cost <= 0.001 + 1e-12, "{cost} m/s from {:?}", d.u_act);
    }
    // Nothing left: no thrust at all, and the decision says why. (From
    // here the free drift carries the deputy away from the chief: the
    // parking backup has nothing to correct either.)
    s.delta_v_used_mps = 20.0;
    let d = rta.filter(&s, &Vector3::new(0.0, 0.0, 1.0)).clone();
    assert_eq!(d.u_act, [0.0; 3]);
    assert!(d.fallback.unwrap().starts_with("fuel_limit"));
}

#[test]
fn commands_still_on_their_way_are_not_spent_twice() {
    // One-tick actuator latency: the sensed Δv lags what the filter has
    // already commanded. Ten steps against a sensed 19.9 m/s that never
    // moves must not command more than the 0.1 m/s left in total.
    let mut rta = Rta::new("multi", model(), 20.0).unwrap();
    let m = model();
    // 15.5 m from the chief, inside the parking clearance (17 m): parking
    // spends on an orbit that keeps what distance there is.
    let mut s = state([3.48, 14.48, 4.31], [0.0025, 0.0067, -0.02]);
    s.delta_v_used_mps = 19.9;
    let mut total = 0.0;
    for _ in 0..10 {
        let d = rta.filter(&s, &Vector3::new(1.0, 1.0, 1.0)).clone();
        total += Vector3::from(d.u_act).abs().sum() / m.mass_kg * m.dt_s;
    }
    assert!(
        total <= 0.1 + 1e-9,
        "{total} m/s commanded against 0.1 left"
    );
    assert!(total > 0.05, "the budget left is still usable: {total}");
}

#[test]
fn directability_validates_and_keeps_old_values() {
    let mut rta = Rta::new("multi", model(), 20.0).unwrap();
    assert!(matches!(
        rta.set_enabled("chief_collision", false),
        Err(RtaError::HardCannotBeDisabled(_))
    ));
    rta.set_enabled("sun_keep_out", false).unwrap();
    let e = rta
        .set_param("speed_limit", "v0_mps", -4.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("v0_mps") && e.contains("keeping 0.2"), "{e}");
    rta.set_param("speed_limit", "v0_mps", 0.3).unwrap();
    assert_eq!(
        rta.params("speed_limit")
            .unwrap()
            .iter()
            .find(|p| p.name == "v0_mps")
            .unwrap()
            .value,
        0.3
    );
    assert!(rta.set_param("nope", "x", 1.0).is_err());
    let mut order: Vec<String> = [
        "sun_keep_out",
        "speed_limit",
        "passively_safe",
        "passively_safe_peer",
        "keep_in_zone",
        "velocity_x",
        "velocity_y",
        "velocity_z",
        "angular_velocity",
        "attitude_sun_exclusion",
        "temperature",
        "battery",
        "comm_pointing",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    rta.set_priority(&order).unwrap();
    assert_eq!(rta.constraint_names()[2], "sun_keep_out");
    order.pop();
    assert!(rta.set_priority(&order).is_err());
    assert!(Rta::new("bogus", model(), 20.0).is_err());
}

#[test]
fn inspection_1v1_is_the_reference_set() {
    let rta = Rta::new("inspection-1v1", model(), 20.0).unwrap();
    let mut names = rta.constraint_names();
    names.sort();
    assert_eq!(
        names,
        [
            "chief_collision",
            "keep_in_zone",
            "passively_safe",
            "speed_limit",
            "sun_keep_out",
            "velocity_x",
            "velocity_y",
            "velocity_z"
        ]
    );
    let a = rta
        .params("chief_collision")
        .unwrap()
        .into_iter()
        .find(|p| p.name == "a_max_mps2")
        .unwrap()
        .value;
    assert!((a - 0.07812).abs() < 1e-5);
}

#[test]
fn a_j2_truth_tightens_every_thrust_row_by_its_mismatch_bound() {
    let s = state([-40.0, 30.0, 5.0], [0.05, -0.1, 0.02]);
    let mut exact = Rta::new("multi", model(), 20.0).unwrap();
    let mut m = model();
    m.truth = crate::state::Truth::TwoBodyJ2;
    let mut j2 = Rta::new("multi", m, 20.0).unwrap();
    exact.evaluate(&s);
    j2.evaluate(&s);
    let d = m
        .truth
        .mismatch_mps2(m.n, s.r_hill_m.norm(), s.v_hill_mps.norm());
    assert!(d > 0.0);
    assert_eq!(exact.rows().len(), j2.rows().len());
    for (a, b) in exact.rows().iter().zip(j2.rows()) {
        let want = a.lg.norm() * m.mass_kg * d;
        assert!(
            (a.lf - b.lf - want).abs() <= 1e-12 * (1.0 + want),
            "{a:?} vs {b:?}"
        );
        assert_eq!((a.h, a.lg), (b.h, b.lg));
    }
    // Exact CWH truth: no margin at all (the reference comparison holds).
    assert_eq!(crate::state::Truth::Cwh.mismatch_mps2(m.n, 50.0, 0.1), 0.0);
}

#[test]
fn with_a_thrust_latency_the_command_is_filtered_where_it_will_act() {
    // Latency 2: the filter's third command acts after its first two; it
    // must be exactly what a latency-free filter answers at the state
    // those two carry the deputy to (exact CWH; the sun turned, t advanced).
    let mut aware = model();
    aware.thrust_latency_ticks = 2;
    let m = model();
    let step = halo_physics::cwh::CwhStep::new(m.n, m.dt_s, m.mass_kg);
    let mut rta = Rta::new("multi", aware, 1e3).unwrap();
    let u_des = Vector3::new(-1.0, 0.3, 0.0);
    let s0 = state([40.0, 5.0, 0.0], [-0.3, 0.0, 0.0]);
    let u1 = Vector3::from(rta.filter(&s0, &u_des).u_act);
    let u2 = Vector3::from(rta.filter(&s0, &u_des).u_act);
    let s = state([30.0, 4.0, 1.0], [-0.4, 0.05, 0.0]);
    let late = rta.filter(&s, &u_des).clone();
    let mut p = s.clone();
    for u in [u1, u2] {
        (p.r_hill_m, p.v_hill_mps) = step.step_rv(&p.r_hill_m, &p.v_hill_mps, &u);
        p.sun_hill =
            nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), -m.n * m.dt_s) * p.sun_hill;
        p.t_s += m.dt_s;
    }
    let now = Rta::new("multi", model(), 1e3)
        .unwrap()
        .filter(&p, &u_des)
        .clone();
    assert!(late.intervened, "the case must bind: {late:?}");
    for k in 0..3 {
        assert!(
            (late.u_act[k] - now.u_act[k]).abs() < 1e-9,
            "{:?} vs {:?}",
            late.u_act,
            now.u_act
        );
    }
    // And not what the latency-free filter answers at the sensed state.
    let blind = Rta::new("multi", model(), 1e3)
        .unwrap()
        .filter(&s, &u_des)
        .clone();
    assert!((Vector3::from(blind.u_act) - Vector3::from(late.u_act)).norm() > 1e-3);
}

#[test]
fn a_latched_deputy_hands_the_shared_condition_to_cooperating_neighbours() {
    // Latched, parking; a neighbour 14 m away closing at 0.3 m/s.
    let run = |cooperative: bool| {
        let mut rta = Rta::new("multi", model(), 20.0).unwrap();
        rta.set_latch_handover_steps(3);
        let mut s = state([60.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        s.delta_v_used_mps = 19.5;
        s.peers = vec![crate::state::Peer::exact(
            2,
            Vector3::new(60.0, 14.0, 0.0),
            Vector3::new(0.0, -0.3, 0.0),
            cooperative,
        )];
        (0..6)
            .map(|_| {
                let d = rta.filter(&s, &Vector3::zeros()).clone();
                assert!(rta.fuel_latched());
                d.binding_names()
                    .iter()
                    .any(|n| n.starts_with("deputy_collision"))
            })
            .collect::<Vec<bool>>()
    };
    // Its share holds for the handover steps, then a cooperating
    // neighbour (which counts it as non-cooperative) takes the whole
    // condition; a non-cooperating one never does, so the row stays.
    let coop = run(true);
    assert!(coop[..3].iter().all(|b| *b), "{coop:?}");
    assert!(coop[4..].iter().all(|b| !*b), "{coop:?}");
    assert!(run(false).iter().all(|b| *b), "{:?}", run(false));
}

#[test]
fn a_failed_thrust_side_is_never_commanded_and_the_barrier_counts_without_it() {
    // 60 m along-track, closing on the chief at 0.6 m/s: braking needs +y.
    let s = state([2.0, 60.0, 0.0], [0.0, -0.6, 0.0]);
    let mut rta = Rta::new("multi", model(), 20.0).unwrap();
    let d = rta.filter(&s, &Vector3::new(0.0, -1.0, 0.0)).clone();
    assert!(d.u_act[1] > 0.0, "brakes with +y: {:?}", d.u_act);
    let chief_h = |rta: &Rta| {
        rta.rows()
            .iter()
            .find(|r| rta.constraint_names()[r.constraint] == "chief_collision")
            .map(|r| r.h)
            .unwrap()
    };
    let h_full = chief_h(&rta);
    rta.set_failed_thrust(FailedThrust::side(1, true));
    for u_des in [
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(0.0, -1.0, 0.0),
        Vector3::new(1.0, 1.0, -1.0),
    ] {
        let d = rta.filter(&s, &u_des).clone();
        assert!(d.u_act[1] <= 0.0, "+y is dead: {:?}", d.u_act);
        // The chief barrier knows there is (almost) no braking left here.
        assert!(
            chief_h(&rta) < h_full - 1.0,
            "{} vs {h_full}",
            chief_h(&rta)
        );
    }
}

/// Closest approach to the chief over one orbit of CWH coasting from `s`.
fn coast_closest(s: &RtaState) -> f64 {
    let n = model().n;
    let x = halo_physics::cwh::state6(&s.r_hill_m, &s.v_hill_mps);
    (0..=4000)
        .map(|k| {
            halo_physics::cwh::free_drift(n, &x, k as f64 * std::f64::consts::TAU / n / 4000.0)
                .fixed_rows::<3>(0)
                .norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Latch `rta` at `s` (19.4 of 20 m/s spent) and fly `steps` ticks of
/// exact CWH with zero primary command; the state after.
fn fly_latched(rta: &mut Rta, mut s: RtaState, steps: usize) -> RtaState {
    let m = model();
    let cwh = halo_physics::cwh::CwhStep::new(m.n, m.dt_s, m.mass_kg);
    s.delta_v_used_mps = 19.4;
    for _ in 0..steps {
        let u = Vector3::from(rta.filter(&s, &Vector3::zeros()).u_act);
        assert!(rta.fuel_latched());
        s.delta_v_used_mps += u.abs().sum() / m.mass_kg * m.dt_s;
        (s.r_hill_m, s.v_hill_mps) = cwh.step_rv(&s.r_hill_m, &s.v_hill_mps, &u);
    }
    s
}

#[test]
fn a_parked_deputy_corrects_a_drift_that_would_carry_it_into_the_chief() {
    // 1.5 mm/s off the closed orbit through 40 m along-track: 27 m of
    // drift in an orbit, into the chief's clearance. The parking deadband
    // used to be 2 mm/s, and this was left to drift.
    let m = model();
    let s = state([0.0, 40.0, 0.0], [m.n * 20.0, 1.5e-3, 0.0]);
    assert!(coast_closest(&s) < 15.0);
    let mut rta = Rta::new("multi", m, 20.0).unwrap();
    let s = fly_latched(&mut rta, s, 20);
    assert!(coast_closest(&s) > 17.0, "{}", coast_closest(&s));
}

#[test]
fn latched_at_the_chief_barrier_the_parking_orbit_is_not_bent_by_it() {
    // Monte Carlo episode 6649: latched 15.5 m out, inside the chief
    // barrier's braking margin (15.5 m). The verified parking orbit keeps
    // the crash radius; the barrier, which wants outward speed there, used
    // to bend every correction off it (the deputy ended on a coast 5 m
    // from the chief).
    let s = state(
        [3.4775684274353726, 14.483913894720308, 4.314174281968596],
        [
            0.002511445667162396,
            0.0066674374799545605,
            -0.01994977237310433,
        ],
    );
    // (Measured over 60 s: with the row, the coast ends 4.3 m from the
    // chief; without it, 15.5 m, for 0.06 m/s.)
    let mut rta = Rta::new("multi", model(), 20.0).unwrap();
    let s = fly_latched(&mut rta, s, 60);
    assert!(coast_closest(&s) > 15.0, "{}", coast_closest(&s));
    assert!(s.delta_v_used_mps - 19.4 < 0.1, "{}", s.delta_v_used_mps);
}

#[test]
fn pushed_at_the_chief_the_filter_holds_the_boundary_without_chattering() {
    // Monte Carlo episode 7556: a primary pushing at the chief holds the
    // deputy on the collision barrier's boundary. There the raw braking
    // root √(2a·d) has an infinite slope, and the sampled loop alternated
    // the thrust's sign every tick (13 m/s of the budget in 1000 s, then a
    // latch whose parking burn it bent off its orbit). Smoothed
    // (`signed_sqrt`), holding costs what the motion on the sphere asks.
    let m = model();
    let mut rta = Rta::new("multi", m, 1e9).unwrap();
    let mut s = state([5.0, 30.0, -3.0], [0.0; 3]);
    let (mut closest, mut flips, mut last) = (f64::INFINITY, 0, 0.0);
    let (mut holding_mps, mut needed_mps) = (0.0, 0.0);
    for k in 0..900 {
        let at_chief = -s.r_hill_m.normalize() * m.u_max_n;
        let u = Vector3::from(rta.filter(&s, &at_chief).u_act);
        if k >= 400 {
            // On the sphere the deputy slides along it: the centripetal
            // v_t²/r plus the tidal 3n²·r (CWH, reference §1) at most is what
            // holding the radius asks, ‖·‖₂; the thrust is spent ‖·‖₁ ≤ √3‖·‖₂.
            let (p, r) = (s.r_hill_m.normalize(), s.r_hill_m.norm());
            let v_t = s.v_hill_mps - p * p.dot(&s.v_hill_mps);
            needed_mps += (v_t.norm_squared() / r + 3.0 * m.n * m.n * r) * m.dt_s;
            holding_mps += u.abs().sum() / m.mass_kg * m.dt_s;
            let outward = u.dot(&s.r_hill_m);
            flips += usize::from(outward * last < 0.0);
            last = outward;
        }
        s = fly(&s, &u.into());
        closest = closest.min(s.r_hill_m.norm());
    }
    assert!(closest > m.limits.keep_out_m, "{closest}");
    // Measured: 0 sign changes and 1.23 m/s smoothed; 150 and 2.64 m/s raw.
    assert!(flips < 10, "{flips} sign changes of the outward thrust");
    assert!(
        holding_mps < 3f64.sqrt() * needed_mps,
        "{holding_mps} m/s over the last 500 s, {needed_mps} m/s needed"
    );
}
