//! The inspection environments against the reference reward, termination and closed forms.

use super::*;

#[test]
fn discrete_actions_cover_the_three_levels_per_axis() {
    assert_eq!(
        Action::Discrete(0).thrust_hill_n(1.0),
        Vector3::new(-1.0, -1.0, -1.0)
    );
    assert_eq!(Action::Discrete(13).thrust_hill_n(1.0), Vector3::zeros());
    assert_eq!(
        Action::Discrete(26).thrust_hill_n(1.0),
        Vector3::new(1.0, 1.0, 1.0)
    );
    assert_eq!(
        Action::Discrete(9 * 2 + 3).thrust_hill_n(1.0),
        Vector3::new(1.0, 0.0, -1.0)
    );
    assert_eq!(
        Action::Continuous([2.0, f64::NAN, -0.5]).thrust_hill_n(1.0),
        Vector3::new(1.0, 0.0, -0.5)
    );
}

#[test]
fn same_seed_same_episode_and_starts_follow_the_reference_distribution() {
    let mut a = InspectionEnv::new(InspectionConfig::default());
    let mut b = InspectionEnv::new(InspectionConfig::default());
    assert_eq!(a.reset(7), b.reset(7));
    for k in 0..200u32 {
        let act = Action::Discrete((k * 7 % 27) as u8);
        assert_eq!(a.step(act), b.step(act));
    }
    for seed in 0..200 {
        a.reset(seed);
        let r = a.state().fixed_rows::<3>(0).norm();
        let v = a.state().fixed_rows::<3>(3).norm();
        assert!((50.0..=100.0).contains(&r) && v <= 0.3 + 1e-12, "{r} {v}");
    }
}

#[test]
fn free_drift_matches_the_closed_form_and_costs_nothing() {
    let mut env = InspectionEnv::new(InspectionConfig::default());
    env.reset(3);
    let x0 = *env.state();
    let mut dv = 0.0;
    for _ in 0..50 {
        let (_, info) = env.step(Action::Discrete(13));
        dv += info.delta_v_mps;
        if info.terminated {
            break;
        }
    }
    let t = env.t_s();
    let exact = halo_physics::cwh::free_drift(MEAN_MOTION_RADPS, &x0, t);
    assert!((env.state() - exact).norm() < 1e-6);
    assert_eq!(dv, 0.0);
}

#[test]
fn reward_counts_new_points_thrust_and_a_crash() {
    let cfg = InspectionConfig::default();
    let mut env = InspectionEnv::new(cfg.clone());
    // Coasting in from 60 m at 1 m/s radially, sun behind the deputy.
    env.reset_to(State6::new(60.0, 0.0, 0.0, -1.0, 0.0, 0.0), 0.0);
    let seen0 = env.observe()[8];
    assert!(seen0 > 0.0, "the lit face in view is seen at the start");
    let (_, first) = env.step(Action::Discrete(13));
    assert_eq!(first.outcome, Outcome::Running);
    assert!((first.reward - 0.01 * first.new_points as f64).abs() < 1e-12);
    // Thrust toward the chief on x only: Δv and its penalty.
    // ix = 0 (−x thrust), iy = iz = 1 (none): index 0·9 + 1·3 + 1.
    let a = Action::Discrete(4);
    let (_, info) = env.step(a);
    let dv = 1.0 / DEPUTY_MASS_KG * cfg.step_s;
    assert!((info.delta_v_mps - dv).abs() < 1e-12);
    assert!((info.reward - (0.01 * info.new_points as f64 - cfg.dv_weight * dv)).abs() < 1e-12);
    let mut last = info;
    for _ in 0..10 {
        if last.terminated {
            break;
        }
        last = env.step(Action::Discrete(13)).1;
    }
    assert_eq!(last.outcome, Outcome::Crash);
    assert!(last.terminated && !last.truncated);
    assert!((last.reward - (0.01 * last.new_points as f64 - 1.0)).abs() < 1e-12);
    // A finished episode stays finished until reset.
    let (_, again) = env.step(Action::Discrete(13));
    assert!(again.terminated && again.reward == 0.0);
}

#[test]
fn the_unseen_cluster_is_reported_where_it_is_on_the_chief_not_from_the_deputy() {
    let mut env = InspectionEnv::new(InspectionConfig::default());
    // Deputy on +x at 60 m, sun along +y (θ₀ = −π/2): the lit points it
    // sees are the +x, +y quarter; the lit ones left are round +y and −x.
    let obs = env.reset_to(
        State6::new(60.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        -std::f64::consts::FRAC_PI_2,
    );
    let to_cluster = Vector3::new(obs[9], obs[10], obs[11]);
    assert!((to_cluster.norm() - 1.0).abs() < 1e-12, "{to_cluster}");
    // A direction from the chief's centre to its lit, unseen side, which
    // says where to fly; from the deputy it would point at the chief
    // (x ≈ −1) whatever was left.
    assert!(to_cluster.y > 0.5 && to_cluster.x > -0.5, "{to_cluster}");
    // The lit unseen points, clustered by k-means, give the same vector.
    let lit_unseen = env.lit_unseen();
    assert!(
        lit_unseen.iter().all(|p| p.y > -1e-9),
        "lit means on the +y side"
    );
    assert!(!lit_unseen.is_empty());
    let r = Vector3::new(60.0, 0.0, 0.0);
    assert!((cluster::nearest_cluster_direction(&lit_unseen, &r) - to_cluster).norm() < 1e-9);
}

#[test]
fn reaching_the_point_target_succeeds_with_the_bonus() {
    // A closed natural-motion ellipse of 60 m (reference §8: x = (ρ/2) sin nt,
    // y = ρ cos nt, z = (√3/2)ρ sin nt) costs nothing and sees the lit
    // faces it passes; with a 20-point target it succeeds.
    let cfg = InspectionConfig {
        success_points: 20,
        ..InspectionConfig::default()
    };
    let mut env = InspectionEnv::new(cfg);
    let n = MEAN_MOTION_RADPS;
    let rho = 60.0;
    env.reset_to(
        State6::new(
            0.0,
            rho,
            0.0,
            rho * n / 2.0,
            0.0,
            3f64.sqrt() / 2.0 * rho * n,
        ),
        1.0,
    );
    let mut last = None;
    for _ in 0..1223 {
        let (_, info) = env.step(Action::Discrete(13));
        if info.terminated || info.truncated {
            last = Some(info);
            break;
        }
    }
    let info = last.expect("the episode ends within the horizon");
    assert_eq!(info.outcome, Outcome::Success, "{info:?}");
    assert!(info.points_seen >= 20 && info.terminated && !info.truncated);
    assert!((info.reward - (0.01 * info.new_points as f64 + 1.0)).abs() < 1e-12);
    assert_eq!(env.episode_delta_v_mps(), 0.0);
    // The ellipse stays clear of the chief and in bounds: no crash.
    let d = env.state().fixed_rows::<3>(0).norm();
    assert!(d > 25.0 && d < 70.0, "{d}");
}

#[test]
fn with_the_rta_in_the_loop_the_same_dive_is_stopped_and_the_intervention_costs() {
    let cfg = InspectionConfig::default();
    // Far out, coasting: the filter passes it, and the step equals the plain one.
    let start = State6::new(300.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut plain = InspectionEnv::new(cfg.clone());
    let mut safe = InspectionEnv::new(cfg.clone())
        .with_rta("inspection-1v1", 0.1)
        .unwrap();
    plain.reset_to(start, 0.0);
    safe.reset_to(start, 0.0);
    let (o1, i1) = plain.step(Action::Discrete(13));
    let (o2, i2) = safe.step(Action::Discrete(13));
    assert_eq!(safe.interventions(), 0);
    assert!((o1[0] - o2[0]).abs() < 1e-9 && (i1.reward - i2.reward).abs() < 1e-12);
    // The dive of `reward_counts_new_points_thrust_and_a_crash`, thrust on
    // toward the chief the whole way: it crashes without the RTA, not with it.
    let dive = State6::new(60.0, 0.0, 0.0, -1.0, 0.0, 0.0);
    let toward = Action::Discrete(4);
    plain.reset_to(dive, 0.0);
    safe.reset_to(dive, 0.0);
    let mut crashed = false;
    let mut penalised = false;
    for _ in 0..60 {
        crashed |= plain.step(toward).1.outcome == Outcome::Crash;
        let (_, info) = safe.step(toward);
        assert_ne!(info.outcome, Outcome::Crash);
        // Flown Δv is per axis of the filtered thrust (at most the full pulse).
        assert!(info.delta_v_mps <= 3.0 / DEPUTY_MASS_KG * cfg.step_s + 1e-12);
        let points = 0.01 * info.new_points as f64;
        penalised |= info.reward < points - cfg.dv_weight * info.delta_v_mps - 1e-9;
        assert!(info.reward <= points - cfg.dv_weight * info.delta_v_mps + 1e-12);
    }
    assert!(crashed);
    assert!(safe.interventions() > 0 && penalised);
    assert!(safe.state().fixed_rows::<3>(0).norm() >= 10.0);
    // The `multi` set's fuel limit (budget cut to 0.5 m/s here) latches
    // within an episode of full thrust, and a new episode starts unlatched.
    let mut fuel = InspectionEnv::new(cfg.clone())
        .with_rta("multi", 0.1)
        .unwrap();
    if let Some(r) = fuel.rta.as_mut() {
        r.fuel_budget_mps = 0.5;
    }
    fuel.reset_to(start, 0.0);
    let full = Action::Discrete(26);
    for _ in 0..40 {
        fuel.step(full);
    }
    assert!(fuel.rta.as_ref().is_some_and(|r| r.fuel_latched()));
    fuel.reset(1);
    assert!(fuel.rta.as_ref().is_some_and(|r| !r.fuel_latched()));
    // Unknown sets are refused.
    assert!(InspectionEnv::new(cfg).with_rta("nope", 0.1).is_err());
}

#[test]
fn the_adaptive_dv_scale_rises_with_success_from_lo_to_hi() {
    // Every episode succeeds at once: no points are needed.
    let cfg = InspectionConfig {
        success_points: 0,
        dv_adaptive: Some((0.001, 0.1)),
        ..InspectionConfig::default()
    };
    let mut env = InspectionEnv::new(cfg);
    assert_eq!(env.dv_weight(), 0.001);
    let mut seen = Vec::new();
    for k in 0..DV_WINDOW as u64 {
        env.reset(k);
        assert_eq!(env.step(Action::Discrete(13)).1.outcome, Outcome::Success);
        seen.push(env.dv_weight());
    }
    // 45 of 100 succeeded: s = 0.5, the geometric middle 0.01.
    assert!((seen[44] - 0.01).abs() < 1e-12, "{}", seen[44]);
    assert!(seen.windows(2).all(|w| w[1] >= w[0]));
    assert!((seen[89] - 0.1).abs() < 1e-12 && (seen[99] - 0.1).abs() < 1e-12);
    // A fixed weight stays put.
    let mut fixed = InspectionEnv::new(InspectionConfig {
        success_points: 0,
        ..InspectionConfig::default()
    });
    fixed.reset(0);
    fixed.step(Action::Discrete(13));
    assert_eq!(fixed.dv_weight(), 0.1);
}

#[test]
fn drifting_out_is_out_of_bounds_and_the_horizon_truncates() {
    let cfg = InspectionConfig {
        bounds_m: 120.0,
        ..InspectionConfig::default()
    };
    let mut env = InspectionEnv::new(cfg);
    env.reset(5);
    let mut out = None;
    for _ in 0..1223 {
        let r = env.state().fixed_rows::<3>(0).into_owned();
        let idx = |x: f64| if x > 0.0 { 2u8 } else { 0u8 };
        let (_, info) = env.step(Action::Discrete(9 * idx(r.x) + 3 * idx(r.y) + idx(r.z)));
        if info.terminated {
            out = Some(info.outcome);
            break;
        }
    }
    assert_eq!(out, Some(Outcome::OutOfBounds));

    let cfg = InspectionConfig {
        horizon_steps: 5,
        success_points: 1000,
        ..InspectionConfig::default()
    };
    let mut env = InspectionEnv::new(cfg);
    env.reset(5);
    let infos: Vec<StepInfo> = (0..5).map(|_| env.step(Action::Discrete(13)).1).collect();
    assert!(infos[..4].iter().all(|i| !i.truncated && !i.terminated));
    assert!(infos[4].truncated && !infos[4].terminated);
}

#[test]
fn vec_env_resets_finished_copies_with_fresh_seeds() {
    let cfg = InspectionConfig {
        horizon_steps: 3,
        ..InspectionConfig::default()
    };
    let mut v = VecEnv::new(cfg, 4, 100);
    let (mut obs, mut infos) = (Vec::new(), Vec::new());
    v.reset(&mut obs);
    let first = obs.clone();
    let acts = vec![Action::Discrete(13); 4];
    for _ in 0..3 {
        v.step(&acts, &mut obs, &mut infos);
    }
    assert!(infos.iter().all(|i| i.truncated));
    // New episodes, new seeds: different starts from the first ones.
    assert!(obs.iter().zip(&first).all(|(a, b)| a != b));
    assert_eq!(obs.len(), 4);
}

#[test]
fn a_tumbling_chief_turns_its_points() {
    let cfg = InspectionConfig {
        tumble: TumbleMode::Chaotic,
        ..InspectionConfig::default()
    };
    let mut env = InspectionEnv::new(cfg);
    env.reset(1);
    let p0 = env.points.hill()[0];
    env.step(Action::Discrete(13));
    assert!((env.points.hill()[0] - p0).norm() > 1e-3);
    assert!((env.points.hill()[0].norm() - INSPECTION_SPHERE_RADIUS_M).abs() < 1e-9);
}

#[test]
fn multi_agent_env_shares_coverage_and_is_deterministic() {
    let run = |seed| {
        let mut env = MultiInspectionEnv::new(InspectionConfig::default(), 3);
        let mut obs = env.reset(seed);
        let mut total = [0.0; 3];
        for t in 0..60u8 {
            let acts: Vec<Action> = (0..3u8)
                .map(|i| Action::Discrete((t + 7 * i) % 27))
                .collect();
            let (o, infos) = env.step(&acts);
            obs = o;
            for (k, f) in infos.iter().enumerate() {
                total[k] += f.reward;
            }
            // Every deputy knows what the fleet has seen.
            let fleet = env.points_seen();
            for a in env.agents() {
                assert_eq!(a.seen().count(), fleet);
            }
            assert!(infos.iter().all(|f| f.points_seen as usize == fleet));
            if infos[0].terminated {
                break;
            }
        }
        (obs, total, env.points_seen())
    };
    let a = run(5);
    assert_eq!(a, run(5));
    assert_ne!(a.0, run(6).0);
    // The fleet saw some points (its starts already show some).
    assert!(a.2 > 0);
}

#[test]
fn deputies_closer_than_10_m_end_the_episode_with_a_penalty() {
    let mut env = MultiInspectionEnv::new(InspectionConfig::default(), 2);
    let a = State6::new(60.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let b = State6::new(60.0, 5.0, 0.0, 0.0, 0.0, 0.0);
    env.reset_to(&[a, b], 0.0);
    let (_, infos) = env.step(&[Action::Discrete(13), Action::Discrete(13)]);
    for f in &infos {
        assert!(f.terminated);
        assert_eq!(f.outcome, Outcome::Crash);
        assert!(f.reward < -0.9, "{}", f.reward);
    }
    // Far apart: nothing ends.
    let b = State6::new(-60.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    env.reset_to(&[a, b], 0.0);
    let (_, infos) = env.step(&[Action::Discrete(13), Action::Discrete(13)]);
    assert!(infos.iter().all(|f| !f.terminated));
}

/// Points ever lit over the two-orbit horizon, flying no thrust.
fn lit_over_the_horizon(tumble: TumbleMode) -> (usize, f64) {
    let mut env = InspectionEnv::new(InspectionConfig {
        tumble,
        ..InspectionConfig::default()
    });
    env.reset(7);
    let hill0 = env.points.hill().to_vec();
    let mut lit = vec![false; hill0.len()];
    let mut drift = 0.0_f64;
    while !env.done {
        let sun = env.sun();
        for (l, p) in lit.iter_mut().zip(env.points.hill()) {
            *l |= p.dot(&sun) > 0.0;
        }
        for (p, p0) in env.points.hill().iter().zip(&hill0) {
            drift = drift.max((p - p0).norm());
        }
        env.step(Action::Discrete(13));
    }
    (lit.iter().filter(|l| **l).count(), drift)
}

#[test]
fn a_chief_fixed_in_hill_stays_put_and_the_sun_lights_every_point_in_two_orbits() {
    // Fixed in Hill's frame (body = Hill = Rz(n·t) from inertial), the
    // points do not move in Hill's frame while the sun turns at −n there
    // (reference §4), so every point is lit at some time of the horizon.
    // Before this was mended the static-hill chief was left inertially
    // fixed: it turned at −n with the sun, and only 51 points were ever lit.
    let (lit, drift_m) = lit_over_the_horizon(TumbleMode::StaticHill);
    assert!(drift_m < 1e-9, "points moved {drift_m} m in Hill's frame");
    assert_eq!(lit, INSPECTION_POINTS, "points ever lit");
    // Fixed inertially, the chief turns with the (inertially fixed) sun:
    // the same hemisphere stays lit, about half the points.
    let (lit, drift_m) = lit_over_the_horizon(TumbleMode::StaticInertial);
    assert!(
        drift_m > 1.0,
        "an inertially fixed chief turns in Hill's frame"
    );
    assert!((45..=55).contains(&lit), "{lit} points ever lit");
}
