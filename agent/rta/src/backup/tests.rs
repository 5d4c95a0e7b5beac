//! The backup controllers against closed forms, brute force and the
//! Monte Carlo's parking cases.

use super::*;
use crate::barrier::test_support::{model, state};
use halo_physics::cwh::{free_drift, state6, CwhStep};
use proptest::prelude::*;

/// Neighbours kept 12 m clear.
fn among(t: &DriftTable) -> ParkAmong<'_> {
    ParkAmong {
        table: t,
        peer_clear_m: 12.0,
    }
}

fn fly(
    mut s: RtaState,
    m: &Model,
    steps: usize,
    ctl: fn(&RtaState, &Model) -> Vector3<f64>,
) -> RtaState {
    let step = CwhStep::new(m.n, m.dt_s, m.mass_kg);
    for _ in 0..steps {
        let u = ctl(&s, m);
        (s.r_hill_m, s.v_hill_mps) = step.step_rv(&s.r_hill_m, &s.v_hill_mps, &u);
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn braking_stops_the_deputy(p in prop::array::uniform3(-200.0f64..200.0), v in prop::array::uniform3(-1.0f64..1.0)) {
        let m = model();
        let s = fly(state(p, v), &m, 30, braking);
        prop_assert!(s.v_hill_mps.norm() < 1e-3, "{}", s.v_hill_mps);
    }

    #[test]
    fn parking_reaches_a_closed_trajectory_that_clears_the_chief(p in prop::array::uniform3(-200.0f64..200.0), v in prop::array::uniform3(-0.5f64..0.5)) {
        let m = model();
        prop_assume!((p[0] * p[0] + p[1] * p[1]).sqrt() > PARK_M + 1.0);
        let s = fly(state(p, v), &m, 30, |s, m| park(s, m, PARK_M, 0.0));
        // No along-track drift: after one orbit of free flight it is back where it was.
        let x = state6(&s.r_hill_m, &s.v_hill_mps);
        let back = free_drift(m.n, &x, std::f64::consts::TAU / m.n);
        prop_assert!((back - x).fixed_rows::<3>(0).norm() < 1e-2, "drift {}", (back - x).fixed_rows::<3>(0).norm());
        prop_assert!(parking_cost(&s, &m, PARK_M) < 1e-3);
        // And the orbit clears: sampled over one period of coasting.
        let closest = (0..=2000)
            .map(|k| free_drift(m.n, &x, k as f64 * std::f64::consts::TAU / m.n / 2000.0).fixed_rows::<3>(0).norm())
            .fold(f64::INFINITY, f64::min);
        prop_assert!(closest >= PARK_M - 1e-3, "closest approach {closest} m");
    }

    #[test]
    fn the_parking_orbit_is_the_cheapest_that_clears(x0 in -100.0f64..100.0, y0 in -100.0f64..100.0, vx in -0.2f64..0.2) {
        prop_assume!((x0 * x0 + y0 * y0).sqrt() > PARK_M + 0.5);
        let n = model().n;
        let (r, v) = (Vector3::new(x0, y0, 0.0), Vector3::new(vx, 0.0, 0.0));
        let vt = parking_velocity(&r, &v, n, PARK_M);
        let s_best = 2.0 * vt[0] / n;
        prop_assert!(clearance_of(x0, y0, s_best) >= PARK_M - 1e-9);
        // Brute force over the centre offset: nothing that keeps the
        // clearance (with the headroom a new orbit keeps) is closer to the current ẋ.
        let rho = x0.hypot(y0);
        let need = if rho > PARK_M + PARK_HEADROOM_M { PARK_M + PARK_HEADROOM_M } else { PARK_M };
        for k in -4000..=4000 {
            let s = k as f64 * 0.1;
            if clearance_of(x0, y0, s) >= need {
                prop_assert!((n * s / 2.0 - vx).abs() >= (vt[0] - vx).abs() - 1e-9, "s {s} beats {s_best}");
            }
        }
    }
}

/// Crash radius plus margin, m.
const PARK_M: f64 = 17.0;

#[test]
fn ellipse_clearance_matches_sampling() {
    for (a, yc) in [
        (10.0, 0.0),
        (10.0, 5.0),
        (10.0, -25.0),
        (3.0, 40.0),
        (20.0, 29.0),
    ] {
        let sampled = (0..100_000)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 100_000.0;
                (a * t.sin()).hypot(yc + 2.0 * a * t.cos())
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            (ellipse_clearance(a, yc) - sampled).abs() < 1e-6,
            "a {a} yc {yc}: {} vs {sampled}",
            ellipse_clearance(a, yc)
        );
    }
}

#[test]
fn a_latch_along_track_does_not_park_on_the_orbit_through_the_chief_sphere() {
    let m = model();
    let orbit_closest = |s: &RtaState| coast_closest(&m, s.r_hill_m, s.v_hill_mps);
    // 15.5 m along-track, at rest: the centred ellipse through it
    // (ẋ = n·y/2) passes 7.75 m from the chief.
    let centred = state([0.0, 15.5, 0.0], [m.n * 15.5 / 2.0, 0.0, 0.0]);
    assert!((orbit_closest(&centred) - 7.75).abs() < 1e-3);
    // The parking choice stays put: at rest along-track is itself a
    // natural-motion equilibrium, 15.5 m away, at no cost.
    let rest = state([0.0, 15.5, 0.0], [0.0; 3]);
    assert_eq!(park(&rest, &m, PARK_M, 0.0), Vector3::zeros());
    assert!(orbit_closest(&rest) >= 15.5 - 1e-9);
    // Drifting inward at 5 cm/s from 40 m along-track: an orbit that clears 17 m.
    let s = fly(state([0.0, 40.0, 0.0], [-0.05, 0.0, 0.0]), &m, 3, |s, m| {
        park(s, m, PARK_M, 0.0)
    });
    assert!(orbit_closest(&s) >= PARK_M - 1e-3, "{}", orbit_closest(&s));
}

/// Closest approach to the chief over one orbit of CWH coasting from (r, v).
fn coast_closest(m: &Model, r: Vector3<f64>, v: Vector3<f64>) -> f64 {
    let x = state6(&r, &v);
    (0..=4000)
        .map(|k| {
            free_drift(m.n, &x, k as f64 * std::f64::consts::TAU / m.n / 4000.0)
                .fixed_rows::<3>(0)
                .norm()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn latched_inside_the_clearance_it_parks_on_the_widest_3d_orbit() {
    // Monte Carlo episode 58 (seed 1): latched 15.5 m from the chief,
    // mostly out of plane. No orbit through the point clears 17 m; the
    // in-plane rule (90 % of the in-plane distance, 6.5 m) parked it on
    // an orbit 8.8 m from the chief — a collision once thrust was lost.
    let m = model();
    let t = DriftTable::new(m.n);
    let s = state([4.468, -4.677, 14.094], [-0.0007, -0.0132, -0.0070]);
    let mut v = s.v_hill_mps;
    let mut s1 = s.clone();
    for _ in 0..5 {
        let u = park_among(&s1, &m, PARK_M, 0.0, Some(among(&t)), f64::INFINITY);
        v += u / m.mass_kg * m.dt_s;
        s1.v_hill_mps = v;
    }
    let closest = coast_closest(&m, s.r_hill_m, v);
    assert!(closest > 14.5, "{closest}");
    // The in-plane rule's orbit, for comparison.
    let v_in_plane = parking_velocity(&s.r_hill_m, &s.v_hill_mps, m.n, PARK_M);
    assert!(coast_closest(&m, s.r_hill_m, v_in_plane) < 10.0);
}

#[test]
fn a_neighbour_unsafe_whatever_it_does_does_not_decide_the_chief_clearance() {
    // Episode 194: latched 15.5 m out of plane with three peers whose own
    // coast is unsafe whatever this deputy does; min(chief, peer) alone
    // would keep the current orbit (10 m from the chief).
    let m = model();
    let t = DriftTable::new(m.n);
    let mut s = state([1.393, 10.822, 11.019], [0.0033, 0.0015, -0.0038]);
    let pe = |r: [f64; 3], v: [f64; 3]| {
        crate::state::Peer::exact(2, Vector3::from(r), Vector3::from(v), true)
    };
    s.peers = vec![
        pe([-22.32, -41.9, -20.3], [0.028, -0.0383, 0.058]),
        pe([28.43, -46.12, 20.4], [-0.0236, -0.0371, -0.0583]),
        pe([45.78, -18.56, -28.6], [-0.0375, -0.0598, -0.0234]),
    ];
    let ps: Vec<_> = s.peers.iter().map(|p| (p.r_hill_m, p.v_hill_mps)).collect();
    let v = widest_orbit(&s, &m, &t, PARK_M, &ps, 12.0, f64::INFINITY);
    assert!(coast_closest(&m, s.r_hill_m, s.v_hill_mps) < 10.5);
    let closest = coast_closest(&m, s.r_hill_m, v);
    assert!(closest > 14.5, "{closest}");
}

#[test]
fn with_too_little_fuel_to_clear_a_neighbour_a_deputy_clear_of_the_chief_stays_put() {
    // On the centred orbit through 60 m along-track (30 m from the
    // chief), a neighbour at rest at −60 m, where that orbit goes half
    // an orbit later.
    let m = model();
    let t = DriftTable::new(m.n);
    let mut s = state([0.0, 60.0, 0.0], [m.n * 30.0, 0.0, 0.0]);
    s.peers = vec![crate::state::Peer::exact(
        2,
        Vector3::new(0.0, -60.0, 0.0),
        Vector3::zeros(),
        true,
    )];
    assert!(coast_closest(&m, s.r_hill_m, s.v_hill_mps) > 29.9);
    let u = |fuel| park_among(&s, &m, PARK_M, 0.0, Some(among(&t)), fuel);
    // With the fuel, it moves to an orbit clear of both …
    let far = u(f64::INFINITY);
    assert!(far.norm() > 0.0);
    let cost = (parking_velocity_with(&s.r_hill_m, &s.v_hill_mps, m.n, PARK_M, |_, _| true)
        - s.v_hill_mps)
        .abs()
        .sum();
    assert!(cost < 1e-12, "the current orbit clears the chief");
    // … without, it does not start a manoeuvre it cannot finish.
    assert_eq!(u(1e-4), Vector3::zeros());
}

#[test]
fn within_the_deadband_the_parked_deputy_coasts() {
    let m = model();
    let r = Vector3::new(30.0, 0.0, 0.0);
    let v_t = parking_velocity(&r, &Vector3::zeros(), m.n, PARK_M);
    // 4 mm/s of along-track drift rate: off every closed orbit.
    let s = state([30.0, 0.0, 0.0], [v_t[0], v_t[1] + 0.004, 0.0]);
    assert_eq!(park(&s, &m, PARK_M, 0.005), Vector3::zeros());
    assert!(park(&s, &m, PARK_M, 0.001).norm() > 0.0);
}

/// Fly `park_among` for `steps` steps of exact CWH from `s` (the velocity
/// changes, the position is held: the burns take a tick or two).
fn park_steps(s: &RtaState, m: &Model, t: &DriftTable, fuel: f64, steps: usize) -> Vector3<f64> {
    let mut s1 = s.clone();
    for _ in 0..steps {
        let u = park_among(&s1, m, PARK_M, 1e-4, Some(among(t)), fuel);
        s1.v_hill_mps += u / m.mass_kg * m.dt_s;
    }
    s1.v_hill_mps
}

#[test]
fn a_drift_inside_the_old_deadband_is_corrected() {
    // On the centred orbit through 40 m along-track (20 m from the chief)
    // but 1.5 mm/s off the closed one in ẏ: within the 2 mm/s deadband the
    // parking backup used to have, and 27 m of along-track drift in one
    // orbit — into the chief's clearance. The coast check sees the drift.
    let m = model();
    let t = DriftTable::new(m.n);
    let s = state([0.0, 40.0, 0.0], [m.n * 20.0, 1.5e-3, 0.0]);
    assert!(coast_closest(&m, s.r_hill_m, s.v_hill_mps) < PARK_M);
    let v = park_steps(&s, &m, &t, f64::INFINITY, 3);
    assert!(coast_closest(&m, s.r_hill_m, v) >= PARK_M - 0.1);
    // On the closed orbit itself, nothing is flown.
    let closed = state([0.0, 40.0, 0.0], [m.n * 20.0, 0.0, 0.0]);
    let u = park_among(&closed, &m, PARK_M, 1e-4, Some(among(&t)), f64::INFINITY);
    assert_eq!(u, Vector3::zeros());
}

#[test]
fn latched_at_the_chief_barrier_it_makes_the_current_point_the_closest_approach() {
    // Monte Carlo episode 6649 (seed 1): an adversary held at the chief's
    // collision barrier latches 15.5 m out. The widest orbit the grid
    // found came 13.2 m from the chief; the orbit on which the current
    // point is the closest approach (r·v = 0) keeps all 15.5 m.
    let m = model();
    let t = DriftTable::new(m.n);
    let s = state(
        [3.4775684274353726, 14.483913894720308, 4.314174281968596],
        [
            0.002511445667162396,
            0.0066674374799545605,
            -0.01994977237310433,
        ],
    );
    let v = park_steps(&s, &m, &t, 0.5, 5);
    let closest = coast_closest(&m, s.r_hill_m, v);
    assert!(closest > 15.0, "{closest}");
    assert!((v - s.v_hill_mps).abs().sum() < 0.5, "within the reserve");
}

#[test]
fn with_a_thruster_failed_it_parks_on_an_orbit_the_others_can_reach() {
    // Monte Carlo episode 7291 (seed 1): −z failed (and found), latched
    // 26 m out near the orbit normal, rising at 9.5 cm/s. The search picked
    // the orbit with ż stopped, which needs −z; the manoeuvre was flown to
    // its end in x and y while ż stayed, leaving the deputy on an orbit
    // nothing checked, 7.8 m from the chief an orbit later. Orbits needing
    // a failed side are not candidates now.
    let mut m = model();
    let t = DriftTable::new(m.n);
    let s = state([0.936, 1.603, 26.465], [-0.072, -0.12, 0.095]);
    let fuel = 1.05;
    let failed = crate::state::FailedThrust::side(2, false);
    // The target as the thrusters left fly it (the plant masks −z).
    let flown = |v_t: Vector3<f64>| s.v_hill_mps + failed.mask(&(v_t - s.v_hill_mps));
    let unaware = parking_target(&s, &m, PARK_M, Some(among(&t)), fuel).expect("a target");
    assert!(unaware[2] < s.v_hill_mps[2], "it wanted −z");
    let c = coast_closest(&m, s.r_hill_m, flown(unaware));
    assert!(c < 10.0, "{c}");
    m.failed_thrust = failed;
    let v_t = parking_target(&s, &m, PARK_M, Some(among(&t)), fuel).expect("a target");
    assert!(failed.reaches(&(v_t - s.v_hill_mps)));
    assert!((v_t - s.v_hill_mps).abs().sum() <= fuel);
    let c = coast_closest(&m, s.r_hill_m, v_t);
    assert!(c >= PARK_M - 0.1, "{c}");
}

/// Closest approach to the chief over one orbit of coasting on the
/// two-body + J2 truth from Hill state (r, v), the chief at `chief`.
fn truth_closest(chief: &halo_physics::orbit::EciState, r: Vector3<f64>, v: Vector3<f64>) -> f64 {
    use halo_physics::orbit::{perturbation, rk4_step, HillFrame};
    let frame = |c: &halo_physics::orbit::EciState| HillFrame::of(c, &perturbation(c, true));
    let (mut c, mut d) = (*chief, frame(chief).from_hill(chief, &state6(&r, &v)));
    let period = std::f64::consts::TAU / model().n;
    (0..period.round() as usize)
        .map(|_| {
            c = rk4_step(&c, &Vector3::zeros(), 1.0, true);
            d = rk4_step(&d, &Vector3::zeros(), 1.0, true);
            frame(&c).to_hill(&c, &d).fixed_rows::<3>(0).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn on_the_j2_truth_the_parking_check_predicts_with_the_truth_s_transitions() {
    // Monte Carlo episode 1162 (seed 1), at the loss of all thrust: parked
    // on a 1.4 km orbit from an equatorial J2 chief, 0.71 m/s left. On CWH
    // the orbit coasts clear and stays; on the truth it passes 0.2 m from
    // the chief 4224 s later. The truth's transition matrices see that and
    // move it, within the fuel, to an orbit the truth keeps clear.
    use halo_physics::orbit::{advance, circular_chief, hill_stm_samples};
    let m = model();
    let s = state(
        [-329.392859511799, 895.0996552789783, -349.48987381893244],
        [0.12374706234497246, 0.6766024629203875, 0.13583472657858636],
    );
    let fuel = 20.0 - 19.28627150750386;
    let chief = advance(&circular_chief(m.n, 0.0), 3000.0, 10.0, true);
    let cwh = DriftTable::new(m.n);
    assert_eq!(
        parking_target(&s, &m, PARK_M, Some(among(&cwh)), fuel),
        None
    );
    assert!(truth_closest(&chief, s.r_hill_m, s.v_hill_mps) < 1.0);
    let period = std::f64::consts::TAU / m.n;
    let truth = DriftTable::from_transitions(m.n, &hill_stm_samples(&chief, true, period, 128, 4));
    let v_t = parking_target(&s, &m, PARK_M, Some(among(&truth)), fuel).expect("a new orbit");
    assert!((v_t - s.v_hill_mps).abs().sum() <= fuel);
    let closest = truth_closest(&chief, s.r_hill_m, v_t);
    assert!(closest >= PARK_M - 1.0, "{closest}");
}
