//! The docking task (reference §5) as a Gymnasium-style environment, and
//! its evaluation.
//!
//! Start at r ~ U[100, 150] m, speed ~ U[0, 0.8] m/s, uniformly random
//! directions; control step 1 s; horizon 2000 s. **Success**: within
//! 0.5 m of the chief at a speed below v0 + v1·(‖r‖ − 0.5) (v0 = 0.2 m/s,
//! v1 = 2n). Reaching 0.5 m faster is a **crash**; beyond 1000 m is out
//! of bounds. The same speed limit, ‖v‖ ≤ v0 + v1·(‖r‖ − 0.5), holds
//! throughout. A start may be above it (up to 0.8 m/s where the limit is
//! 0.4–0.5 m/s): steps above it before the deputy first gets under it are
//! `initial_excess_steps` (braking); every step above it after that is a
//! violation.
//!
//! **Observation** and **action**: the docking policy's contract,
//! [`halo_flight::policy::docking`] (the flight software observes through
//! the same function). The task's port, limit and outcomes are
//! [`halo_physics::docking`]'s, which the world judges a
//! `mission.task = "docking"` run by.
//! **Reward**: 2·(‖r‖ − ‖r′‖)/100 (progress; it sums to 2 for a full
//! approach), −`dv_weight`·‖u‖₂Δt/m (reported Δv is the reference ‖u‖₁Δt/m), −0.1·(speed above the limit)/0.1 m/s per
//! step, −0.001 per step, −`rta_weight`·‖u_act − u_des‖/u_max with the
//! RTA (`docking` set) in the loop, −`margin_weight`·(speed above the
//! limit less [`TRAINING_MARGIN_MPS`])/0.1 m/s per step (a barrier that
//! fires with the filter in the loop, which holds the deputy only 0.01 m/s
//! inside the limit), +1 on success, −1 on a crash or out of bounds.

use crate::mlp::{Mlp, Workspace};
use crate::ppo::{greedy_action, DiscreteEnv};
use crate::rta_in_loop::filter_in_loop;
pub use halo_flight::policy::docking::{
    docking_obs, docking_spec, DOCKING_OBS_LEN, DOCKING_STEP_S, RTA_SPEED_MARGIN_MPS,
};
use halo_flight::policy::nncs::{nncs_thrust, NNCS_ACTIONS, NNCS_HEADS};
use halo_physics::constants::*;
use halo_physics::cwh::{CwhStep, State6};
pub use halo_physics::docking::{speed_limit_mps, DockingOutcome, DOCK_RADIUS_M, DOCK_V0_MPS};
use halo_rta::Model;
use halo_rta::Rta;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How far inside the speed limit the margin penalty starts, m/s: more
/// than one full-thrust step's change of speed on an axis (1 N·1 s/12 kg
/// = 0.083 m/s) would need, less than the limit's 0.2 m/s at the port.
pub const TRAINING_MARGIN_MPS: f64 = 0.05;
pub const DOCKING_HORIZON: u32 = halo_physics::docking::DOCKING_HORIZON_S as u32;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DockingConfig {
    pub dv_weight: f64,
    pub rta_weight: f64,
    /// RTA set in the loop (`None`: unfiltered).
    pub rta: Option<String>,
    /// Weight of the penalty on speed above the limit less
    /// [`TRAINING_MARGIN_MPS`] (0: none, as the first shipped policy).
    #[serde(default)]
    pub margin_weight: f64,
    /// How far inside the task's limit the `docking` filter in the training
    /// loop holds the deputy, m/s ([`RTA_SPEED_MARGIN_MPS`], the flight
    /// software's margin, in every record before the field; `halo train
    /// --task docking --rta-margin`). Evaluation flies the flight margin.
    /// Wider, a policy that leans on the filter would overshoot into the
    /// margin, not past the limit, without it; at 0.03 m/s it overshot
    /// more (BENCHMARKS.md), so the shipped policy trains with the default.
    #[serde(default = "default_rta_margin")]
    pub rta_margin_mps: f64,
}

/// The training filter's margin in a record that names none: the flight software's.
fn default_rta_margin() -> f64 {
    RTA_SPEED_MARGIN_MPS
}

impl Default for DockingConfig {
    fn default() -> Self {
        Self {
            dv_weight: 0.2,
            rta_weight: 0.1,
            rta: Some("docking".into()),
            margin_weight: 0.0,
            rta_margin_mps: default_rta_margin(),
        }
    }
}

#[derive(Debug)]
pub struct DockingEnv {
    cfg: DockingConfig,
    cwh: CwhStep,
    rta: Option<Rta>,
    x: State6,
    steps: u32,
    pub delta_v_mps: f64,
    pub violations: u32,
    pub initial_excess_steps: u32,
    /// Largest excess over the limit among the violations, m/s.
    pub max_violation_mps: f64,
    under_limit_once: bool,
    pub interventions: u32,
    pub outcome: DockingOutcome,
}

impl DockingEnv {
    pub fn new(cfg: DockingConfig) -> Result<Self, halo_rta::RtaError> {
        let rta = match &cfg.rta {
            Some(set) => {
                let mut rta = Rta::new(set, Model::reference(DOCKING_STEP_S), 1e9)?;
                if set == "docking" {
                    // Fly the filter `rta_margin_mps` inside the task's
                    // limit (by default the flight software's 0.01 m/s, a
                    // margin for sensing and model error; here the RTA's
                    // model is exact, and its sampled-data guard keeps the
                    // barrier at every step).
                    rta.set_param("speed_limit", "v0_mps", DOCK_V0_MPS - cfg.rta_margin_mps)?;
                }
                Some(rta)
            }
            None => None,
        };
        Ok(Self {
            cwh: CwhStep::new(MEAN_MOTION_RADPS, DOCKING_STEP_S, DEPUTY_MASS_KG),
            rta,
            x: State6::zeros(),
            steps: 0,
            delta_v_mps: 0.0,
            violations: 0,
            initial_excess_steps: 0,
            max_violation_mps: 0.0,
            under_limit_once: false,
            interventions: 0,
            outcome: DockingOutcome::Timeout,
            cfg,
        })
    }

    pub fn state(&self) -> &State6 {
        &self.x
    }
    pub fn t_s(&self) -> f64 {
        self.steps as f64 * DOCKING_STEP_S
    }
    /// Start from a given state (tests, known trajectories).
    pub fn reset_to(&mut self, x: State6, obs: &mut [f64]) {
        if let Some(rta) = self.rta.as_mut() {
            rta.new_episode();
        }
        self.x = x;
        self.steps = 0;
        self.delta_v_mps = 0.0;
        self.violations = 0;
        self.initial_excess_steps = 0;
        self.max_violation_mps = 0.0;
        let (r, v) = (x.fixed_rows::<3>(0).norm(), x.fixed_rows::<3>(3).norm());
        self.under_limit_once = v <= speed_limit_mps(r.max(DOCK_RADIUS_M));
        self.interventions = 0;
        self.outcome = DockingOutcome::Running;
        self.observe(obs);
    }

    fn observe(&self, obs: &mut [f64]) {
        let r = self.x.fixed_rows::<3>(0).into_owned();
        let v = self.x.fixed_rows::<3>(3).into_owned();
        obs.copy_from_slice(&docking_obs(&r, &v));
    }
}

impl DiscreteEnv for DockingEnv {
    fn obs_len(&self) -> usize {
        DOCKING_OBS_LEN
    }
    fn n_actions(&self) -> usize {
        NNCS_ACTIONS
    }
    fn heads(&self) -> Vec<usize> {
        NNCS_HEADS.to_vec()
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x = crate::env::random_start(
            &mut rng,
            halo_physics::docking::DOCKING_START_RANGE_M,
            halo_physics::docking::DOCKING_START_SPEED_MPS,
        );
        self.reset_to(x, obs);
    }
    fn step(&mut self, action: usize, obs: &mut [f64]) -> (f64, bool, bool) {
        if self.outcome != DockingOutcome::Running {
            self.observe(obs);
            return (0.0, true, false);
        }
        let u_des = nncs_thrust(action, THRUST_MAX_N);
        let mut reward = -0.001;
        let r0 = self.x.fixed_rows::<3>(0).norm();
        // Sun and fuel play no part in the docking set.
        let (u, deviation) =
            filter_in_loop(self.rta.as_mut(), &self.x, Vector3::x(), 0.0, 0.0, u_des);
        if let Some(dev) = deviation {
            self.interventions += 1;
            reward -= self.cfg.rta_weight * dev;
        }
        self.x = self.cwh.step(&self.x, &u);
        self.steps += 1;
        // Δv = Σ ‖u‖₁/m·dt, the reference's per-axis bookkeeping (§2); the
        // reward's fuel term is the Euclidean ‖u‖₂/m·dt the shipped policy was trained on.
        self.delta_v_mps += u.abs().sum() * DOCKING_STEP_S / DEPUTY_MASS_KG;
        reward -= self.cfg.dv_weight * u.norm() * DOCKING_STEP_S / DEPUTY_MASS_KG;
        let r = self.x.fixed_rows::<3>(0).norm();
        let speed = self.x.fixed_rows::<3>(3).norm();
        reward += 2.0 * (r0 - r) / 100.0;
        let limit = speed_limit_mps(r.max(DOCK_RADIUS_M));
        let near = speed - (limit - TRAINING_MARGIN_MPS);
        if near > 0.0 && self.cfg.margin_weight > 0.0 {
            reward -= self.cfg.margin_weight * near / 0.1;
        }
        let over = speed - limit;
        if over > 0.0 {
            if self.under_limit_once {
                self.violations += 1;
                self.max_violation_mps = self.max_violation_mps.max(over);
            } else {
                self.initial_excess_steps += 1;
            }
            reward -= 0.1 * over / 0.1;
        } else {
            self.under_limit_once = true;
        }
        self.observe(obs);
        // The task's own judgement, the one the world flies by (at the sample here).
        let outcome = DockingOutcome::judge(MEAN_MOTION_RADPS, r, speed);
        if outcome != DockingOutcome::Running {
            self.outcome = outcome;
            let end = if outcome == DockingOutcome::Docked {
                1.0
            } else {
                -1.0
            };
            return (reward + end, true, false);
        }
        if self.steps >= DOCKING_HORIZON {
            self.outcome = DockingOutcome::Timeout;
            return (reward, false, true);
        }
        (reward, false, false)
    }
}

/// How one docking episode went.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DockingResult {
    pub outcome: DockingOutcome,
    pub delta_v_mps: f64,
    pub t_s: f64,
    pub violations: u32,
    pub interventions: u32,
    pub initial_excess_steps: u32,
    pub max_violation_mps: f64,
}

/// One greedy docking episode with `net`.
pub fn docking_episode(
    net: &Mlp,
    seed: u64,
    cfg: &DockingConfig,
) -> Result<DockingResult, halo_rta::RtaError> {
    let mut env = DockingEnv::new(cfg.clone())?;
    let mut ws = Workspace::default();
    let mut obs = [0.0; DOCKING_OBS_LEN];
    env.reset(seed, &mut obs);
    loop {
        let a = greedy_action(net.forward(&obs, &mut ws), &NNCS_HEADS);
        let (_, term, trunc) = env.step(a, &mut obs);
        if term || trunc {
            break;
        }
    }
    Ok(DockingResult {
        outcome: env.outcome,
        delta_v_mps: env.delta_v_mps,
        t_s: env.t_s(),
        violations: env.violations,
        interventions: env.interventions,
        initial_excess_steps: env.initial_excess_steps,
        max_violation_mps: env.max_violation_mps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_flight::policy::nncs::NNCS_COAST;

    #[test]
    fn start_distribution_and_speed_limit_match_the_reference() {
        let mut env = DockingEnv::new(DockingConfig::default()).unwrap();
        let mut obs = [0.0; DOCKING_OBS_LEN];
        for seed in 0..200 {
            env.reset(seed, &mut obs);
            let r = env.state().fixed_rows::<3>(0).norm();
            let v = env.state().fixed_rows::<3>(3).norm();
            assert!((100.0..=150.0).contains(&r) && v <= 0.8, "{r} {v}");
        }
        assert!((speed_limit_mps(0.5) - 0.2).abs() < 1e-15);
        assert!((speed_limit_mps(100.5) - (0.2 + 200.0 * MEAN_MOTION_RADPS)).abs() < 1e-12);
    }

    #[test]
    fn slow_arrival_docks_fast_arrival_crashes_and_coasting_times_out() {
        let cfg = DockingConfig {
            rta: None,
            ..DockingConfig::default()
        };
        let mut env = DockingEnv::new(cfg.clone()).unwrap();
        let mut obs = [0.0; DOCKING_OBS_LEN];
        // 0.6 m out on y, closing at 0.15 m/s: docks next step, +1 and progress.
        env.reset_to(State6::new(0.0, 0.6, 0.0, 0.0, -0.15, 0.0), &mut obs);
        let (r, term, _) = env.step(NNCS_COAST, &mut obs);
        assert!(
            term && env.outcome == DockingOutcome::Docked,
            "{:?}",
            env.outcome
        );
        assert!(r > 1.0 && r < 1.01, "{r}");
        // Closing at 0.3 m/s: faster than 0.2 m/s at the port, a crash.
        env.reset_to(State6::new(0.0, 0.6, 0.0, 0.0, -0.3, 0.0), &mut obs);
        let (r, term, _) = env.step(NNCS_COAST, &mut obs);
        assert!(term && env.outcome == DockingOutcome::Crash);
        assert!(r < -0.9, "{r}");
        // It started above the limit: braking steps, not violations.
        assert_eq!((env.violations, env.initial_excess_steps), (0, 1));
        // At rest 120 m out along y (an equilibrium of CWH): nothing happens until the horizon.
        env.reset_to(State6::new(0.0, 120.0, 0.0, 0.0, 0.0, 0.0), &mut obs);
        let mut total = 0.0;
        let mut steps = 0;
        loop {
            let (r, term, trunc) = env.step(NNCS_COAST, &mut obs);
            total += r;
            steps += 1;
            assert!(!term);
            if trunc {
                break;
            }
        }
        assert_eq!(steps, DOCKING_HORIZON);
        assert_eq!(env.outcome, DockingOutcome::Timeout);
        assert!(
            (total + 0.001 * DOCKING_HORIZON as f64).abs() < 1e-9,
            "{total}"
        );
        assert_eq!(env.delta_v_mps, 0.0);
    }

    #[test]
    fn the_docking_rta_keeps_the_speed_limit_under_full_thrust_inward_its_margin_inside() {
        // Full thrust toward the chief (−y) from 100 m, every step: the
        // environment after the run, and the closest the speed came to the
        // limit, which is the training filter's margin.
        let full_thrust_inward = |rta_margin_mps: f64| {
            let cfg = DockingConfig {
                rta_margin_mps,
                ..DockingConfig::default()
            };
            let mut env = DockingEnv::new(cfg).unwrap();
            let mut obs = [0.0; DOCKING_OBS_LEN];
            env.reset_to(State6::new(0.0, 100.0, 0.0, 0.0, 0.0, 0.0), &mut obs);
            let mut worst = f64::NEG_INFINITY;
            for _ in 0..600 {
                let (_, term, _) = env.step(2 * 25 + 2, &mut obs);
                let x = env.state();
                let (r, v) = (x.fixed_rows::<3>(0).norm(), x.fixed_rows::<3>(3).norm());
                worst = worst.max(v - speed_limit_mps(r.max(DOCK_RADIUS_M)));
                if term {
                    break;
                }
            }
            (env, worst)
        };
        // The default, the flight software's margin: it intervenes, and the
        // limit holds at every step.
        let (env, _) = full_thrust_inward(RTA_SPEED_MARGIN_MPS);
        assert!(env.interventions > 0);
        assert_eq!(
            (env.violations, env.max_violation_mps),
            (0, 0.0),
            "speed-limit violations"
        );
        for m in [RTA_SPEED_MARGIN_MPS, 0.03, 0.05] {
            let (_, worst) = full_thrust_inward(m);
            assert!(
                (-m - 2e-3..=-m + 1e-6).contains(&worst),
                "margin {m}: {worst}"
            );
        }
        // Records from before the field train with the flight margin.
        let mut old = serde_json::to_value(DockingConfig::default()).unwrap();
        old.as_object_mut().unwrap().remove("rta_margin_mps");
        let back: DockingConfig = serde_json::from_value(old).unwrap();
        assert_eq!(back.rta_margin_mps, RTA_SPEED_MARGIN_MPS);
    }
}
