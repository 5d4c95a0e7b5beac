//! The NNCS's training task, `waypoint`: fly to the waypoint the planner
//! commanded and arrive at the commanded time. The observation and action
//! are the flight software's contract, [`halo_flight::policy::nncs`].
//!
//! **Task** (`waypoint`): start at r ~ U[50, 100] m, speed ~ U[0, 0.3]
//! m/s; fly `hops` hops to random dodecahedron viewpoints (radius
//! U[50, 80] m) with hop times drawn from `hop_times_s` (default {300,
//! 600, 1200} s; train on every hop time the planner will command, `halo
//! train --task waypoint --hop-times`). Reward per
//! step: `shape_weight`·(‖Δv_req(s)‖ − ‖Δv_req(s′)‖) before the coast
//! window (the correction a step paid off; it sums to the correction
//! left at coast entry, so it cannot be gamed by waiting),
//! −`track_weight`·0.01·min(‖Δv_req‖/0.1, 5) (a running cost on the
//! correction still owed), −`dv_weight`·‖u‖₂Δt/m (reported Δv is the reference ‖u‖₁Δt/m), −`rta_weight`·‖u_act −
//! u_des‖/u_max when the RTA is in the loop (Hamilton et al. 2023: the
//! filter helps training only if intervening is penalised), and at each
//! arrival −`miss_weight`·min(‖r − r_wp‖/10 m, 3), and −`drift_weight`
//! per step whose free drift would enter `drift_radius_m` (default the 15 m
//! crash radius) before the
//! arrival time (and within `drift_horizon_s`, default [`DRIFT_HORIZON_S`]): it fires with the RTA in
//! the loop, which guards only the 10 m contact sphere, as soon as the
//! deputy stops short of its departure burn. A crash (‖r‖ < 15 m)
//! terminates with −1.

use crate::ppo::DiscreteEnv;
use crate::rta_in_loop::filter_in_loop;
use halo_flight::policy::nncs::{
    in_sun_cone, nncs_obs, nncs_thrust, required_dv, transfer_dv, COAST_S, HOP_TIMES_S,
    NNCS_ACTIONS, NNCS_HEADS, NNCS_OBS_LEN, NNCS_STEP_S,
};
use halo_physics::constants::*;
use halo_physics::cwh::{free_drift, state6, transfer_velocity, CwhStep, State6};
use halo_physics::sun::sun_hill;
use halo_rta::Model;
use halo_rta::Rta;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Reward weights and settings of the `waypoint` task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WaypointConfig {
    pub dv_weight: f64,
    pub shape_weight: f64,
    pub track_weight: f64,
    pub miss_weight: f64,
    pub rta_weight: f64,
    /// RTA set in the training loop (`None`: no filter).
    pub rta: Option<String>,
    pub hops: u32,
    /// Hop times the waypoints are drawn from, s (`halo train --task
    /// waypoint --hop-times`).
    #[serde(default = "default_hop_times")]
    pub hop_times_s: Vec<f64>,
    /// Weight of the per-step penalty on a free drift into the crash radius
    /// (0: none, as every NNCS before the field).
    #[serde(default)]
    pub drift_weight: f64,
    /// Draw only waypoints whose free-drift transfer from the deputy passes
    /// no closer than this to the chief, m, as the planner's
    /// `guidance.min_pass_distance_m` does (0: any, as every NNCS before
    /// the field; `halo train --task waypoint --min-pass`).
    #[serde(default)]
    pub min_pass_m: f64,
    /// Radius the drift penalty guards, m (the 15 m crash radius in every
    /// record before the field; `halo train --task waypoint --drift-radius`).
    /// Wider, it fires on the near misses that precede a crash, which are
    /// far more frequent than crashes in training.
    #[serde(default = "default_drift_radius")]
    pub drift_radius_m: f64,
    /// Longest look-ahead of the drift penalty, s ([`DRIFT_HORIZON_S`] in
    /// every record before the field; `halo train --task waypoint
    /// --drift-horizon`). As long as the hop, it fires from the hop's first
    /// step until the departure burn is flown.
    #[serde(default = "default_drift_horizon")]
    pub drift_horizon_s: f64,
}

/// Longest look-ahead of the drift penalty by default, s.
pub const DRIFT_HORIZON_S: f64 = 600.0;

/// Does the free drift from `x` enter `radius_m` of the chief within
/// `horizon_s`? (30 samples of the closed-form CWH solution.)
fn drifts_within(x: &State6, horizon_s: f64, radius_m: f64) -> bool {
    (1..=30).any(|k| {
        let t = horizon_s * k as f64 / 30.0;
        free_drift(MEAN_MOTION_RADPS, x, t)
            .fixed_rows::<3>(0)
            .norm()
            < radius_m
    })
}

/// The drift penalty's radius in a record that names none: the crash radius.
fn default_drift_radius() -> f64 {
    CRASH_RADIUS_M
}

/// The drift penalty's look-ahead in a record that names none.
fn default_drift_horizon() -> f64 {
    DRIFT_HORIZON_S
}

/// The hop times of a record that names none: those every NNCS before the
/// field existed trained on.
fn default_hop_times() -> Vec<f64> {
    HOP_TIMES_S.to_vec()
}

impl Default for WaypointConfig {
    fn default() -> Self {
        Self {
            dv_weight: 0.5,
            shape_weight: 1.0,
            track_weight: 0.2,
            miss_weight: 0.2,
            rta_weight: 0.1,
            rta: Some("inspection-1v1".into()),
            hops: 3,
            hop_times_s: default_hop_times(),
            drift_weight: 0.0,
            min_pass_m: 0.0,
            drift_radius_m: default_drift_radius(),
            drift_horizon_s: default_drift_horizon(),
        }
    }
}

/// One `waypoint` episode.
#[derive(Debug)]
pub struct WaypointEnv {
    cfg: WaypointConfig,
    cwh: CwhStep,
    rta: Option<Rta>,
    rng: ChaCha8Rng,
    viewpoints: Vec<Vector3<f64>>,
    x: State6,
    t_s: f64,
    r_wp: Vector3<f64>,
    t_arrive_s: f64,
    hop: u32,
    sun_theta0: f64,
    delta_v_mps: f64,
    pub interventions: u64,
    misses: Vec<f64>,
    done: bool,
}

impl WaypointEnv {
    pub fn new(cfg: WaypointConfig) -> Result<Self, halo_rta::RtaError> {
        let model = Model::reference(NNCS_STEP_S);
        let rta = match &cfg.rta {
            Some(set) => Some(Rta::new(set, model, 20.0)?),
            None => None,
        };
        Ok(Self {
            cwh: CwhStep::new(MEAN_MOTION_RADPS, NNCS_STEP_S, DEPUTY_MASS_KG),
            rta,
            rng: ChaCha8Rng::seed_from_u64(0),
            viewpoints: halo_flight::guidance::dodecahedron(1.0),
            x: State6::zeros(),
            t_s: 0.0,
            r_wp: Vector3::zeros(),
            t_arrive_s: 0.0,
            hop: 0,
            sun_theta0: 0.0,
            delta_v_mps: 0.0,
            interventions: 0,
            misses: Vec::new(),
            done: true,
            cfg,
        })
    }

    pub fn delta_v_mps(&self) -> f64 {
        self.delta_v_mps
    }

    fn r(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(0).into_owned()
    }
    fn v(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(3).into_owned()
    }

    /// The next waypoint: a viewpoint within 75° of the current one (the
    /// planner's hop limit) and clear of the sun keep-out cone at arrival
    /// (the planner does not choose those either).
    fn new_target(&mut self) {
        let here = if self.hop == 0 { self.r() } else { self.r_wp };
        // An empty list (a hand-made record) draws from the defaults.
        let times: &[f64] = match self.cfg.hop_times_s.as_slice() {
            [] => &HOP_TIMES_S,
            t => t,
        };
        let h = times[self.rng.random_range(0..times.len())];
        let sun = sun_hill(self.sun_theta0, MEAN_MOTION_RADPS, self.t_s + h);
        let mut near: Vec<Vector3<f64>> = self
            .viewpoints
            .iter()
            .filter(|p| {
                let a = p.angle(&here);
                a > 0.1 && a < 75f64.to_radians() && !in_sun_cone(p, &sun)
            })
            .copied()
            .collect();
        let radius: f64 = self.rng.random_range(50.0..80.0);
        if self.cfg.min_pass_m > 0.0 {
            // The planner's clearance rule (Guidance::candidates): from
            // where the deputy is, the transfer must stay min_pass_m out.
            let r = self.r();
            let clear: Vec<Vector3<f64>> = near
                .iter()
                .filter(|p| {
                    transfer_velocity(MEAN_MOTION_RADPS, &r, &(*p * radius), h)
                        .is_some_and(|v| !drifts_within(&state6(&r, &v), h, self.cfg.min_pass_m))
                })
                .copied()
                .collect();
            // None clear (rare): the planner would widen its search; train
            // on the unfiltered hops rather than stop.
            if !clear.is_empty() {
                near = clear;
            }
        }
        self.r_wp = if near.is_empty() {
            here.normalize() * radius
        } else {
            near[self.rng.random_range(0..near.len())] * radius
        };
        self.t_arrive_s = self.t_s + h;
    }

    fn observe(&self, obs: &mut [f64]) {
        let o = nncs_obs(
            MEAN_MOTION_RADPS,
            &self.r(),
            &self.v(),
            &self.r_wp,
            self.t_arrive_s - self.t_s,
        );
        obs.copy_from_slice(&o);
    }
}

impl DiscreteEnv for WaypointEnv {
    fn obs_len(&self) -> usize {
        NNCS_OBS_LEN
    }
    fn n_actions(&self) -> usize {
        NNCS_ACTIONS
    }
    fn heads(&self) -> Vec<usize> {
        NNCS_HEADS.to_vec()
    }

    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.x = crate::env::random_start(&mut self.rng, (50.0, 100.0), (0.0, 0.3));
        self.sun_theta0 = self.rng.random_range(0.0..std::f64::consts::TAU);
        self.t_s = 0.0;
        self.hop = 0;
        self.delta_v_mps = 0.0;
        self.interventions = 0;
        if let Some(rta) = self.rta.as_mut() {
            rta.new_episode();
        }
        self.misses.clear();
        self.done = false;
        self.new_target();
        self.observe(obs);
    }

    fn step(&mut self, action: usize, obs: &mut [f64]) -> (f64, bool, bool) {
        self.step_thrust(nncs_thrust(action, THRUST_MAX_N), obs)
    }
}

/// The same task with continuous thrust, a ∈ [−1, 1]³ × u_max (for the
/// discrete-vs-continuous comparison).
impl crate::ppo::ContinuousEnv for WaypointEnv {
    fn obs_len(&self) -> usize {
        NNCS_OBS_LEN
    }
    fn act_dim(&self) -> usize {
        3
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        DiscreteEnv::reset(self, seed, obs)
    }
    fn step(&mut self, a: &[f64], obs: &mut [f64]) -> (f64, bool, bool) {
        let c = |x: Option<&f64>| {
            x.copied()
                .filter(|x| x.is_finite())
                .unwrap_or(0.0)
                .clamp(-1.0, 1.0)
        };
        let u = Vector3::new(c(a.first()), c(a.get(1)), c(a.get(2))) * THRUST_MAX_N;
        self.step_thrust(u, obs)
    }
}

impl WaypointEnv {
    /// Arrival misses so far, m (one per completed hop).
    pub fn misses_m(&self) -> &[f64] {
        &self.misses
    }

    fn step_thrust(&mut self, u_des: Vector3<f64>, obs: &mut [f64]) -> (f64, bool, bool) {
        if self.done {
            self.observe(obs);
            return (0.0, true, false);
        }
        let cfg = &self.cfg;
        let mut reward = 0.0;
        let t_go = self.t_arrive_s - self.t_s;
        let owed_before = (t_go > COAST_S)
            .then(|| transfer_dv(MEAN_MOTION_RADPS, &self.r(), &self.v(), &self.r_wp, t_go).norm());
        let sun = sun_hill(self.sun_theta0, MEAN_MOTION_RADPS, self.t_s);
        let (u, deviation) = filter_in_loop(
            self.rta.as_mut(),
            &self.x,
            sun,
            self.delta_v_mps,
            self.t_s,
            u_des,
        );
        if let Some(dev) = deviation {
            self.interventions += 1;
            reward -= cfg.rta_weight * dev;
        }
        self.x = self.cwh.step(&self.x, &u);
        self.t_s += NNCS_STEP_S;
        // Δv = Σ ‖u‖₁/m·dt, the reference's per-axis bookkeeping (§2); the
        // reward's fuel term is the Euclidean ‖u‖₂/m·dt the shipped NNCS was trained on.
        self.delta_v_mps += u.abs().sum() * NNCS_STEP_S / DEPUTY_MASS_KG;
        reward -= cfg.dv_weight * u.norm() * NNCS_STEP_S / DEPUTY_MASS_KG;
        let owed = required_dv(
            MEAN_MOTION_RADPS,
            &self.r(),
            &self.v(),
            &self.r_wp,
            self.t_arrive_s - self.t_s,
        );
        reward -= cfg.track_weight * 0.01 * (owed.norm() / 0.1).min(5.0);
        if let Some(before) = owed_before {
            let after = transfer_dv(
                MEAN_MOTION_RADPS,
                &self.r(),
                &self.v(),
                &self.r_wp,
                self.t_arrive_s - self.t_s,
            )
            .norm();
            reward += cfg.shape_weight * (before - after).clamp(-1.0, 1.0);
        }
        if cfg.drift_weight > 0.0 {
            let horizon = (self.t_arrive_s - self.t_s).min(cfg.drift_horizon_s);
            if horizon > 0.0 && drifts_within(&self.x, horizon, cfg.drift_radius_m) {
                reward -= cfg.drift_weight;
            }
        }
        if self.r().norm() < CRASH_RADIUS_M {
            self.done = true;
            self.observe(obs);
            return (reward - 1.0, true, false);
        }
        let mut truncated = false;
        if self.t_s >= self.t_arrive_s - 0.5 * NNCS_STEP_S {
            let miss = (self.r() - self.r_wp).norm();
            self.misses.push(miss);
            reward -= self.cfg.miss_weight * (miss / 10.0).min(3.0);
            self.hop += 1;
            if self.hop >= self.cfg.hops {
                self.done = true;
                truncated = true;
            } else {
                self.new_target();
            }
        }
        self.observe(obs);
        (reward, false, truncated)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_flight::policy::nncs::NNCS_COAST;
    use halo_physics::cwh::transfer_velocity;

    #[test]
    fn coasting_on_a_perfect_transfer_costs_only_the_arrival_miss() {
        let mut env = WaypointEnv::new(WaypointConfig {
            rta: None,
            hops: 1,
            ..WaypointConfig::default()
        })
        .unwrap();
        let mut obs = [0.0; NNCS_OBS_LEN];
        env.reset(3, &mut obs);
        // Put the deputy on the exact transfer to its waypoint.
        let t_go = env.t_arrive_s;
        let r = env.r();
        let v0 = transfer_velocity(MEAN_MOTION_RADPS, &r, &env.r_wp, t_go).unwrap();
        env.x = State6::new(r.x, r.y, r.z, v0.x, v0.y, v0.z);
        let mut total = 0.0;
        let mut steps = 0;
        loop {
            let (rew, term, trunc) = env.step(NNCS_COAST, &mut obs);
            total += rew;
            steps += 1;
            assert!(!term);
            if trunc {
                break;
            }
        }
        assert_eq!(steps as f64, t_go);
        // Free drift on the transfer arrives exactly: no Δv, no miss, nothing owed.
        assert!(total.abs() < 1e-6, "{total}");
        assert_eq!(env.delta_v_mps(), 0.0);
    }

    #[test]
    fn hops_are_drawn_from_the_configured_hop_times_and_old_records_keep_the_old_ones() {
        let mut obs = [0.0; NNCS_OBS_LEN];
        let mut seen = std::collections::BTreeSet::new();
        for (times, expect) in [
            (vec![2400.0], vec![2400]),
            (vec![300.0, 2400.0], vec![300, 2400]),
            (HOP_TIMES_S.to_vec(), vec![300, 600, 1200]),
        ] {
            let mut env = WaypointEnv::new(WaypointConfig {
                rta: None,
                hop_times_s: times,
                ..WaypointConfig::default()
            })
            .unwrap();
            seen.clear();
            for seed in 0..40 {
                env.reset(seed, &mut obs);
                seen.insert(env.t_arrive_s as u32);
            }
            assert_eq!(seen.iter().copied().collect::<Vec<_>>(), expect);
        }
        // A record from before the field (every shipped NNCS until it) reads
        // back with the hop times it trained on.
        let mut old = serde_json::to_value(WaypointConfig::default()).unwrap();
        for new_field in [
            "hop_times_s",
            "drift_weight",
            "min_pass_m",
            "drift_radius_m",
            "drift_horizon_s",
        ] {
            old.as_object_mut().unwrap().remove(new_field);
        }
        let back: WaypointConfig = serde_json::from_value(old).unwrap();
        assert_eq!(back.hop_times_s, HOP_TIMES_S.to_vec());
        assert_eq!(back, WaypointConfig::default());
    }

    #[test]
    fn the_drift_penalty_fires_while_coasting_would_enter_its_radius() {
        let only_drift = |w: f64, radius: f64| WaypointConfig {
            rta: None,
            dv_weight: 0.0,
            shape_weight: 0.0,
            track_weight: 0.0,
            miss_weight: 0.0,
            drift_weight: w,
            drift_radius_m: radius,
            ..WaypointConfig::default()
        };
        // One coasting step from `x`, `t_go_s` before the arrival: (reward, terminated).
        let coast = |cfg: WaypointConfig, x: State6, t_go_s: f64| {
            let mut obs = [0.0; NNCS_OBS_LEN];
            let mut env = WaypointEnv::new(cfg).unwrap();
            env.reset(1, &mut obs);
            env.x = x;
            env.t_arrive_s = env.t_s + t_go_s;
            let (rew, term, _) = env.step(NNCS_COAST, &mut obs);
            (rew, term)
        };
        let closing = State6::new(0.0, 40.0, 0.0, 0.0, -0.2, 0.0);
        let z0 = State6::new(0.0, 0.0, 80.0, 0.0, 0.0, 0.0);
        // At rest 80 m out on z the drift is z(t) = 80·cos(n·t) (CWH
        // out-of-plane, Curtis eq. 7.53): after 600 s, 80·cos(0.6n).
        let z600 = 80.0 * (MEAN_MOTION_RADPS * 600.0).cos();
        assert!((65.0..66.0).contains(&z600), "{z600}");
        for (w, radius, x, expect) in [
            // 40 m out on y closing at 0.2 m/s: inside 15 m in about 125 s.
            (0.3, CRASH_RADIUS_M, closing, -0.3),
            (0.0, CRASH_RADIUS_M, closing, 0.0),
            // The z drift never nears 15 m, but it enters a radius just
            // outside its 600 s point, and not one just inside it.
            (0.3, CRASH_RADIUS_M, z0, 0.0),
            (0.3, z600 + 0.5, z0, -0.3),
            (0.3, z600 - 0.5, z0, 0.0),
        ] {
            // 1200 s to go: the full 600 s look-ahead.
            let (rew, term) = coast(only_drift(w, radius), x, 1200.0);
            assert!(!term);
            assert!((rew - expect).abs() < 1e-12, "w {w}: {rew}");
        }
        // A longer look-ahead sees further along the same drift: a radius
        // between the 600 s and the 1100 s points.
        let z1100 = 80.0 * (MEAN_MOTION_RADPS * 1100.0).cos();
        for (horizon, expect) in [(DRIFT_HORIZON_S, 0.0), (1100.0, -0.3)] {
            let cfg = WaypointConfig {
                drift_horizon_s: horizon,
                ..only_drift(0.3, 0.5 * (z600 + z1100))
            };
            let (rew, _) = coast(cfg, z0, 1200.0);
            assert!((rew - expect).abs() < 1e-12, "horizon {horizon}: {rew}");
        }
        // A drift that would enter only after the arrival time is not penalised.
        let (rew, _) = coast(only_drift(0.3, CRASH_RADIUS_M), closing, 60.0);
        assert_eq!(rew, 0.0);
    }

    #[test]
    fn with_a_min_pass_every_drawn_hop_clears_the_chief_and_without_one_some_do_not() {
        // The closest approach of each drawn hop's free-drift transfer, m.
        let closest = |min_pass_m: f64| -> Vec<f64> {
            let cfg = WaypointConfig {
                hop_times_s: vec![2400.0],
                min_pass_m,
                ..WaypointConfig::default()
            };
            let mut env = WaypointEnv::new(cfg).unwrap();
            let mut obs = [0.0; NNCS_OBS_LEN];
            (0..300u64)
                .map(|seed| {
                    env.reset(seed, &mut obs);
                    let r = env.r();
                    let v = transfer_velocity(MEAN_MOTION_RADPS, &r, &env.r_wp, 2400.0).unwrap();
                    (1..=300)
                        .map(|k| {
                            free_drift(MEAN_MOTION_RADPS, &state6(&r, &v), 8.0 * k as f64)
                                .fixed_rows::<3>(0)
                                .norm()
                        })
                        .fold(f64::INFINITY, f64::min)
                })
                .collect()
        };
        let any = closest(0.0);
        assert!(any.iter().any(|&d| d < 25.0), "no close hop to filter");
        let clear = closest(25.0);
        // 30 samples in the filter, 300 here: a pass may dip a little
        // between the filter's samples.
        let worst = clear.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(worst > 22.0, "closest pass {worst} m");
        let inside = clear.iter().filter(|&&d| d < 25.0).count();
        assert!(
            inside * 20 < clear.len(),
            "{inside} of {} inside 25 m",
            clear.len()
        );
    }

    #[test]
    fn thrusting_costs_its_delta_v_and_the_rta_penalty_applies_when_it_intervenes() {
        let cfg = WaypointConfig {
            track_weight: 0.0,
            shape_weight: 0.0,
            miss_weight: 0.0,
            ..WaypointConfig::default()
        };
        let mut env = WaypointEnv::new(cfg.clone()).unwrap();
        let mut obs = [0.0; NNCS_OBS_LEN];
        env.reset(1, &mut obs);
        // Full thrust outward along z, out of the sun's plane and far from
        // every constraint boundary: Δv = 1/12 m/s.
        env.x = State6::new(0.0, 0.0, 80.0, 0.0, 0.0, 0.0);
        let a = 2 * 25 + 2 * 5 + 4;
        let (rew, _, _) = env.step(a, &mut obs);
        let dv = 1.0 / DEPUTY_MASS_KG;
        assert!(
            (env.delta_v_mps() - dv).abs() < 1e-12,
            "{} {}",
            env.delta_v_mps(),
            env.interventions
        );
        assert!((rew + cfg.dv_weight * dv).abs() < 1e-9, "{rew}");
        // Full thrust on x and y together: the reported Δv is per-axis (‖u‖₁,
        // reference §2), the reward's fuel term Euclidean (‖u‖₂).
        let mut free = WaypointEnv::new(WaypointConfig {
            rta: None,
            ..cfg.clone()
        })
        .unwrap();
        free.reset(1, &mut obs);
        free.x = env.x;
        let (rew2, _, _) = free.step(4 * 25 + 4 * 5 + 2, &mut obs);
        assert!((free.delta_v_mps() - 2.0 * dv).abs() < 1e-12);
        assert!(
            (rew2 + cfg.dv_weight * dv * 2f64.sqrt()).abs() < 1e-9,
            "{rew2}"
        );
        // Heading at the chief fast from 16 m: the RTA cuts the thrust, and that is penalised.
        env.x = State6::new(0.0, 16.0, 0.0, 0.0, -0.3, 0.0);
        let before = env.interventions;
        let (rew, _, _) = env.step(2 * 25 + 2, &mut obs); // thrust (0, −1, 0)
        assert!(env.interventions > before);
        assert!(rew < -cfg.dv_weight * dv - 1e-6, "{rew}");
    }
}
