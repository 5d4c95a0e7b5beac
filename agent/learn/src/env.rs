//! The translational inspection task (reference §5) as a Gymnasium-style
//! environment: `reset(seed) -> obs`, `step(action) -> (obs, reward,
//! terminated, truncated, info)`, and [`VecEnv`] over many copies with
//! automatic reset. [`MultiInspectionEnv`] is the multi-agent variant: K
//! deputies sharing coverage, one action and one reward per deputy.
//!
//! Physics is the dynamics server's own code: the exact discrete CWH step
//! ([`CwhStep`], zero-order-hold thrust), the reference sun
//! ([`sun_hill`]), the chief's tumble modes ([`initial_body`], torque-free
//! rigid body), the Fibonacci inspection points and the camera's
//! field-of-view / visible-cap / lit test ([`Camera::sees`]). The camera
//! points at the chief (translational task).
//!
//! Reference definitions (physics-and-safety.md §5): start at
//! r ~ U[50, 100] m with speed ~ U[0, 0.3] m/s in a uniformly random
//! direction; policy step 10 s; horizon 1223 steps (2 orbits). Terminated
//! on a crash (‖r‖ < 15 m), out of bounds (‖r‖ > 800 m) or success (≥ 99 of
//! the 100 points seen); truncated at the horizon. Reward: +0.01 per newly
//! seen point, +1 on success, −1 on a crash or leaving the bounds, and
//! −`dv_weight`·Δv (m/s) for the step's thrust.

use crate::rta_in_loop::filter_in_loop;
use halo_physics::attitude::{RigidBody, Wheels};
use halo_physics::chief::{initial_body, TumbleMode};
use halo_physics::constants::*;
use halo_physics::cwh::{CwhStep, State6};
use halo_physics::inspection::{fibonacci_points, Camera};
use halo_physics::random::unit_z_phi;
use halo_physics::sun::sun_hill;
use halo_rta::Model;
use halo_rta::{Rta, RtaError};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Observation length: r/100 m (3), v/0.5 m/s (3), sun unit vector x, y
/// (2), fraction of points seen (1), unit direction from the deputy to the
/// centroid of the lit points not yet seen (3, zeros if none), ‖r‖/100 (1).
pub const OBS_LEN: usize = 13;

/// Thrust command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// One of 27: per axis −u_max, 0, +u_max; index = 9·ix + 3·iy + iz with
    /// i ∈ {0, 1, 2} ↦ {−1, 0, +1}.
    Discrete(u8),
    /// Per axis in [−1, 1] × u_max (clamped).
    Continuous([f64; 3]),
}

impl Action {
    pub const DISCRETE_COUNT: u8 = 27;

    /// Thrust in Hill's frame, N.
    pub fn thrust_hill_n(&self, u_max_n: f64) -> Vector3<f64> {
        match *self {
            Action::Discrete(k) => {
                let k = k.min(Self::DISCRETE_COUNT - 1);
                let level = |i: u8| (i as f64 - 1.0) * u_max_n;
                Vector3::new(level(k / 9), level((k / 3) % 3), level(k % 3))
            }
            Action::Continuous(a) => Vector3::from(a).map(|x| {
                if x.is_finite() {
                    x.clamp(-1.0, 1.0) * u_max_n
                } else {
                    0.0
                }
            }),
        }
    }
}

/// Task settings (reference values by default).
#[derive(Debug, Clone)]
pub struct InspectionConfig {
    pub tumble: TumbleMode,
    /// Chief tumble rate for the spinning modes, rad/s.
    pub tumble_rate_radps: f64,
    pub step_s: f64,
    pub horizon_steps: u32,
    pub crash_radius_m: f64,
    pub bounds_m: f64,
    /// Points to see for success.
    pub success_points: usize,
    pub dv_weight: f64,
    /// Adaptive Δv scale (lo, hi) for training, after the reference's scale
    /// that adapts between −0.001 and −0.1: the weight is lo·(hi/lo)^s with
    /// s the success rate of the last [`DV_WINDOW`] episodes / 0.9 (capped
    /// at 1), so fuel costs little until the task is solved. `None`: fixed
    /// `dv_weight`.
    pub dv_adaptive: Option<(f64, f64)>,
    pub start_radius_m: (f64, f64),
    pub start_speed_mps: (f64, f64),
}

impl Default for InspectionConfig {
    fn default() -> Self {
        Self {
            tumble: TumbleMode::StaticHill,
            tumble_rate_radps: 0.005,
            step_s: 10.0,
            horizon_steps: 1223,
            crash_radius_m: CRASH_RADIUS_M,
            bounds_m: 800.0,
            success_points: 99,
            dv_weight: 0.1,
            dv_adaptive: None,
            start_radius_m: (50.0, 100.0),
            start_speed_mps: (0.0, 0.3),
        }
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Running,
    Success,
    Crash,
    OutOfBounds,
    Horizon,
}

/// What `step` returns besides the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub outcome: Outcome,
    pub new_points: u32,
    pub points_seen: u32,
    pub delta_v_mps: f64,
    pub t_s: f64,
}

/// One inspection episode.
#[derive(Debug)]
pub struct InspectionEnv {
    cfg: InspectionConfig,
    cwh: CwhStep,
    /// The RTA in the loop, if any ([`InspectionEnv::with_rta`]): it filters
    /// the held thrust every `cwh_rta` sub-step (1 s) of a policy step.
    rta: Option<Rta>,
    cwh_rta: CwhStep,
    rta_weight: f64,
    /// Sub-steps on which the RTA changed the command, this episode.
    interventions: u64,
    /// Outcomes (success or not) of the last [`DV_WINDOW`] episodes, and
    /// the Δv weight in force (see [`InspectionConfig::dv_adaptive`]).
    recent: std::collections::VecDeque<bool>,
    dv_weight: f64,
    camera: Camera,
    points_body: Vec<Vector3<f64>>,
    points_hill: Vec<Vector3<f64>>,
    seen: Vec<bool>,
    seen_count: u32,
    x: State6,
    chief: RigidBody,
    sun_theta0: f64,
    steps: u32,
    delta_v_mps: f64,
    done: bool,
    outcome: Outcome,
    /// Camera boresight in Hill's frame when not pointed at the chief
    /// (set by the 6-DOF task each step).
    boresight_hill: Option<Vector3<f64>>,
}

/// Episodes the adaptive Δv scale looks back over.
pub const DV_WINDOW: usize = 100;

/// 1 s sub-steps of a policy step when the RTA is in the loop.
fn rta_substeps(step_s: f64) -> usize {
    step_s.round().max(1.0) as usize
}

/// A start state at distance ~ U[r0, r1] m and speed ~ U[v0, v1] m/s, both
/// in uniformly random directions (the reference start distributions).
pub fn random_start(rng: &mut ChaCha8Rng, (r0, r1): (f64, f64), (v0, v1): (f64, f64)) -> State6 {
    let r = unit_z_phi(rng) * rng.random_range(r0..=r1);
    let v = unit_z_phi(rng) * rng.random_range(v0..=v1);
    halo_physics::cwh::state6(&r, &v)
}

impl InspectionEnv {
    pub fn new(cfg: InspectionConfig) -> Self {
        let n = MEAN_MOTION_RADPS;
        let points_body = fibonacci_points(INSPECTION_POINTS, INSPECTION_SPHERE_RADIUS_M);
        let rta_step_s = cfg.step_s / rta_substeps(cfg.step_s) as f64;
        Self {
            cwh: CwhStep::new(n, cfg.step_s, DEPUTY_MASS_KG),
            rta: None,
            cwh_rta: CwhStep::new(n, rta_step_s, DEPUTY_MASS_KG),
            rta_weight: 0.0,
            interventions: 0,
            recent: std::collections::VecDeque::with_capacity(DV_WINDOW),
            dv_weight: cfg.dv_adaptive.map_or(cfg.dv_weight, |(lo, _)| lo),
            camera: Camera {
                half_fov_rad: (CAMERA_FOV_DEG / 2.0).to_radians(),
                sphere_radius_m: INSPECTION_SPHERE_RADIUS_M,
            },
            points_hill: points_body.clone(),
            seen: vec![false; points_body.len()],
            points_body,
            seen_count: 0,
            x: State6::zeros(),
            chief: RigidBody::new(
                UnitQuaternion::identity(),
                Vector3::zeros(),
                Vector3::from(CHIEF_INERTIA_KGM2),
            ),
            sun_theta0: 0.0,
            steps: 0,
            delta_v_mps: 0.0,
            done: true,
            outcome: Outcome::Running,
            boresight_hill: None,
            cfg,
        }
    }

    /// Put RTA set `set` in the loop: each policy step's thrust is held as
    /// 1 s sub-steps, each filtered (the RTA's own control period), and the
    /// reward loses `rta_weight`·mean(‖u_act − u_des‖/u_max) over the step
    /// (Hamilton et al. 2023: intervention must be penalised).
    pub fn with_rta(mut self, set: &str, rta_weight: f64) -> Result<Self, RtaError> {
        let h = self.cfg.step_s / rta_substeps(self.cfg.step_s) as f64;
        self.rta = Some(Rta::new(set, Model::reference(h), 20.0)?);
        self.rta_weight = rta_weight;
        Ok(self)
    }

    /// The Δv weight in force (fixed, or adapted to recent success).
    pub fn dv_weight(&self) -> f64 {
        self.dv_weight
    }

    fn adapt_dv_weight(&mut self, success: bool) {
        let Some((lo, hi)) = self.cfg.dv_adaptive else {
            return;
        };
        if self.recent.len() == DV_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(success);
        let rate = self.recent.iter().filter(|s| **s).count() as f64 / DV_WINDOW as f64;
        self.dv_weight = lo * (hi / lo).powf((rate / 0.9).min(1.0));
    }

    /// Sub-steps this episode on which the RTA in the loop intervened.
    pub fn interventions(&self) -> u64 {
        self.interventions
    }

    /// Point the camera along `b` (Hill's frame) instead of at the chief;
    /// `None` restores chief pointing.
    pub fn set_boresight_hill(&mut self, b: Option<Vector3<f64>>) {
        self.boresight_hill = b.filter(|v| v.norm() > 0.0).map(|v| v.normalize());
    }

    pub fn config(&self) -> &InspectionConfig {
        &self.cfg
    }

    /// Deputy state [r; v] in Hill's frame, m and m/s.
    pub fn state(&self) -> &State6 {
        &self.x
    }

    pub fn t_s(&self) -> f64 {
        self.steps as f64 * self.cfg.step_s
    }

    /// Start an episode: the same seed gives the same episode.
    pub fn reset(&mut self, seed: u64) -> [f64; OBS_LEN] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.x = random_start(&mut rng, self.cfg.start_radius_m, self.cfg.start_speed_mps);
        self.sun_theta0 = rng.random_range(0.0..std::f64::consts::TAU);
        let n = MEAN_MOTION_RADPS;
        self.chief = initial_body(
            self.cfg.tumble,
            Vector3::from(CHIEF_INERTIA_KGM2),
            UnitQuaternion::identity(),
            Vector3::new(0.0, 0.0, n),
            self.cfg.tumble_rate_radps,
        );
        self.seen.iter_mut().for_each(|s| *s = false);
        self.seen_count = 0;
        self.steps = 0;
        self.delta_v_mps = 0.0;
        self.interventions = 0;
        if let Some(rta) = self.rta.as_mut() {
            rta.new_episode();
        }
        self.done = false;
        self.outcome = Outcome::Running;
        self.update_points();
        // Points already in view at the start count as seen (no reward).
        self.inspect();
        self.observe()
    }

    /// Start an episode from a given deputy state and sun angle (known
    /// trajectories, evaluation), with the chief in its initial attitude.
    pub fn reset_to(&mut self, x_hill: State6, sun_theta0_rad: f64) -> [f64; OBS_LEN] {
        self.reset(0);
        self.x = x_hill;
        self.sun_theta0 = sun_theta0_rad;
        self.seen.iter_mut().for_each(|s| *s = false);
        self.seen_count = 0;
        self.inspect();
        self.observe()
    }

    /// Chief body → Hill at the current time; Hill turns at n about ẑ.
    fn update_points(&mut self) {
        let q_inertial_to_hill =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -MEAN_MOTION_RADPS * self.t_s());
        let rot = (q_inertial_to_hill * self.chief.q_body_to_inertial).to_rotation_matrix();
        for (h, b) in self.points_hill.iter_mut().zip(&self.points_body) {
            *h = rot * b;
        }
    }

    fn sun(&self) -> Vector3<f64> {
        sun_hill(self.sun_theta0, MEAN_MOTION_RADPS, self.t_s())
    }

    /// Mark newly seen points; returns how many.
    fn inspect(&mut self) -> u32 {
        let r = self.x.fixed_rows::<3>(0).into_owned();
        let d = r.norm();
        if d <= 0.0 {
            return 0;
        }
        let boresight = self.boresight_hill.unwrap_or(-r / d);
        let sun = self.sun();
        let mut new = 0;
        for (p, s) in self.points_hill.iter().zip(self.seen.iter_mut()) {
            if !*s && self.camera.sees(p, &r, &boresight, &sun) {
                *s = true;
                new += 1;
            }
        }
        self.seen_count += new;
        new
    }

    /// The observation (see [`OBS_LEN`]).
    pub fn observe(&self) -> [f64; OBS_LEN] {
        let r = self.x.fixed_rows::<3>(0).into_owned();
        let v = self.x.fixed_rows::<3>(3).into_owned();
        let sun = self.sun();
        let mut centroid = Vector3::zeros();
        let mut k = 0;
        for (p, s) in self.points_hill.iter().zip(&self.seen) {
            if !*s && p.dot(&sun) > 0.0 {
                centroid += p;
                k += 1;
            }
        }
        let to_unseen = if k > 0 {
            let d = centroid / k as f64 - r;
            let n = d.norm();
            if n > 0.0 {
                d / n
            } else {
                Vector3::zeros()
            }
        } else {
            Vector3::zeros()
        };
        [
            r.x / 100.0,
            r.y / 100.0,
            r.z / 100.0,
            v.x / 0.5,
            v.y / 0.5,
            v.z / 0.5,
            sun.x,
            sun.y,
            self.seen_count as f64 / self.seen.len() as f64,
            to_unseen.x,
            to_unseen.y,
            to_unseen.z,
            r.norm() / 100.0,
        ]
    }

    /// Advance one policy step. After the episode has ended, call `reset`
    /// (a step on a finished episode changes nothing and is flagged
    /// terminated again).
    pub fn step(&mut self, action: Action) -> ([f64; OBS_LEN], StepInfo) {
        if self.done {
            let info = StepInfo {
                reward: 0.0,
                terminated: true,
                truncated: false,
                outcome: Outcome::Running,
                new_points: 0,
                points_seen: self.seen_count,
                delta_v_mps: 0.0,
                t_s: self.t_s(),
            };
            return (self.observe(), info);
        }
        let u = action.thrust_hill_n(THRUST_MAX_N);
        let mut rta_cost = 0.0;
        // Δv of the thrust flown, per-axis thrusters: Σ ‖u‖₁/m·dt (reference §2).
        let t0 = self.t_s();
        let dv = if let Some(rta) = self.rta.as_mut() {
            let sub = rta_substeps(self.cfg.step_s);
            let h = self.cfg.step_s / sub as f64;
            let mut dv = 0.0;
            for k in 0..sub {
                let t = t0 + k as f64 * h;
                let sun = sun_hill(self.sun_theta0, MEAN_MOTION_RADPS, t);
                let used = self.delta_v_mps + dv;
                let (u_act, deviation) = filter_in_loop(Some(&mut *rta), &self.x, sun, used, t, u);
                if let Some(d) = deviation {
                    self.interventions += 1;
                    rta_cost += d / sub as f64;
                }
                self.x = self.cwh_rta.step(&self.x, &u_act);
                dv += u_act.abs().sum() / DEPUTY_MASS_KG * h;
            }
            dv
        } else {
            self.x = self.cwh.step(&self.x, &u);
            u.abs().sum() / DEPUTY_MASS_KG * self.cfg.step_s
        };
        self.delta_v_mps += dv;
        // Chief attitude: torque-free, 1 s sub-steps.
        let mut no_wheels = Wheels::default();
        let sub = self.cfg.step_s.ceil().max(1.0) as usize;
        let h = self.cfg.step_s / sub as f64;
        if self.cfg.tumble != TumbleMode::StaticHill
            && self.cfg.tumble != TumbleMode::StaticInertial
        {
            for _ in 0..sub {
                self.chief.step(&mut no_wheels, &Vector3::zeros(), h);
            }
        }
        self.steps += 1;
        self.update_points();
        let new = self.inspect();
        let d = self.x.fixed_rows::<3>(0).norm();
        let outcome = if d < self.cfg.crash_radius_m {
            Outcome::Crash
        } else if d > self.cfg.bounds_m {
            Outcome::OutOfBounds
        } else if self.seen_count as usize >= self.cfg.success_points {
            Outcome::Success
        } else if self.steps >= self.cfg.horizon_steps {
            Outcome::Horizon
        } else {
            Outcome::Running
        };
        // Reference reward (§5).
        let mut reward = 0.01 * new as f64 - self.dv_weight * dv - self.rta_weight * rta_cost;
        reward += match outcome {
            Outcome::Success => 1.0,
            Outcome::Crash | Outcome::OutOfBounds => -1.0,
            _ => 0.0,
        };
        let terminated = matches!(
            outcome,
            Outcome::Success | Outcome::Crash | Outcome::OutOfBounds
        );
        let truncated = outcome == Outcome::Horizon;
        self.done = terminated || truncated;
        self.outcome = outcome;
        if self.done {
            self.adapt_dv_weight(outcome == Outcome::Success);
        }
        let info = StepInfo {
            reward,
            terminated,
            truncated,
            outcome,
            new_points: new,
            points_seen: self.seen_count,
            delta_v_mps: dv,
            t_s: self.t_s(),
        };
        (self.observe(), info)
    }

    /// Δv used so far this episode, m/s.
    pub fn episode_delta_v_mps(&self) -> f64 {
        self.delta_v_mps
    }

    /// How the episode ended (`Running` while it goes on).
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }

    /// Points seen so far (by this deputy, or shared into it).
    pub fn points_seen(&self) -> u32 {
        self.seen_count
    }

    /// Which points have been seen (by this deputy, or shared into it).
    pub fn seen(&self) -> &[bool] {
        &self.seen
    }

    /// Mark the points `seen` by others as seen here too, without reward:
    /// the coverage a fleet shares.
    pub fn share_seen(&mut self, seen: &[bool]) {
        for (s, o) in self.seen.iter_mut().zip(seen) {
            if *o && !*s {
                *s = true;
                self.seen_count += 1;
            }
        }
    }
}

/// The multi-agent inspection task (`inspection-multi`, reference §5):
/// K deputies (3 by default) around one chief share coverage of its
/// points. Every deputy is an [`InspectionEnv`] with the same chief and
/// sun; after each step the union of what they have seen is shared with
/// all. A deputy's reward is its own reference reward: +0.01 per point it
/// saw that nobody had seen before this step (two deputies that see a
/// point in the same step both count it), −Δv. Everyone gets +1 when the
/// fleet reaches the success count. A crash, leaving the bounds, or two
/// deputies closer than `collision_m` ends the episode for all, with −1
/// for those involved.
#[derive(Debug)]
pub struct MultiInspectionEnv {
    agents: Vec<InspectionEnv>,
    union: Vec<bool>,
    pub collision_m: f64,
}

impl MultiInspectionEnv {
    pub fn new(cfg: InspectionConfig, deputies: usize) -> Self {
        let agents: Vec<InspectionEnv> = (0..deputies.max(1))
            .map(|_| InspectionEnv::new(cfg.clone()))
            .collect();
        Self {
            union: vec![false; INSPECTION_POINTS],
            agents,
            collision_m: COLLISION_DISTANCE_M,
        }
    }

    pub fn agents(&self) -> &[InspectionEnv] {
        &self.agents
    }

    /// Points the fleet has seen.
    pub fn points_seen(&self) -> usize {
        self.union.iter().filter(|s| **s).count()
    }

    fn share(&mut self) {
        for a in &self.agents {
            for (u, s) in self.union.iter_mut().zip(a.seen()) {
                *u |= *s;
            }
        }
        for a in self.agents.iter_mut() {
            a.share_seen(&self.union);
        }
    }

    /// Start an episode: each deputy at its own random start, one common
    /// sun angle; the same seed gives the same episode.
    pub fn reset(&mut self, seed: u64) -> Vec<[f64; OBS_LEN]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sun: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let k = self.agents.len() as u64;
        for (i, a) in self.agents.iter_mut().enumerate() {
            a.reset(seed.wrapping_mul(k + 1).wrapping_add(i as u64 + 1));
            let x = *a.state();
            a.reset_to(x, sun);
        }
        self.union.iter_mut().for_each(|u| *u = false);
        self.share();
        self.agents.iter().map(|a| a.observe()).collect()
    }

    /// Start from given deputy states and sun angle (known trajectories).
    pub fn reset_to(&mut self, xs: &[State6], sun_theta0_rad: f64) -> Vec<[f64; OBS_LEN]> {
        for (a, x) in self.agents.iter_mut().zip(xs) {
            a.reset_to(*x, sun_theta0_rad);
        }
        self.union.iter_mut().for_each(|u| *u = false);
        self.share();
        self.agents.iter().map(|a| a.observe()).collect()
    }

    /// Step every deputy with its action (missing actions coast).
    pub fn step(&mut self, actions: &[Action]) -> (Vec<[f64; OBS_LEN]>, Vec<StepInfo>) {
        let coast = Action::Discrete(13);
        let mut infos: Vec<StepInfo> = self
            .agents
            .iter_mut()
            .enumerate()
            .map(|(i, a)| a.step(*actions.get(i).unwrap_or(&coast)).1)
            .collect();
        self.share();
        let n = self.agents.len();
        let mut hit = vec![false; n];
        for i in 0..n {
            for j in i + 1..n {
                let d = (self.agents[i].state() - self.agents[j].state())
                    .fixed_rows::<3>(0)
                    .norm();
                if d < self.collision_m {
                    hit[i] = true;
                    hit[j] = true;
                }
            }
        }
        let success = self.points_seen() >= self.agents[0].config().success_points;
        let ended = success || hit.iter().any(|h| *h) || infos.iter().any(|f| f.terminated);
        for (k, f) in infos.iter_mut().enumerate() {
            if hit[k] && f.outcome != Outcome::Crash {
                f.reward -= 1.0;
                f.outcome = Outcome::Crash;
            }
            if success && f.outcome != Outcome::Success && f.outcome != Outcome::Crash {
                f.reward += 1.0;
                f.outcome = Outcome::Success;
            }
            f.points_seen = self.points_seen() as u32;
            if ended {
                f.terminated = true;
                f.truncated = false;
            }
        }
        (self.agents.iter().map(|a| a.observe()).collect(), infos)
    }
}

/// Many environments stepped together; a finished one is reset with the
/// next seed of its stream (seed = base + k·copies + index), and the
/// returned observation is the new episode's first.
#[derive(Debug)]
pub struct VecEnv {
    envs: Vec<InspectionEnv>,
    base_seed: u64,
    episodes: Vec<u64>,
}

impl VecEnv {
    pub fn new(cfg: InspectionConfig, copies: usize, base_seed: u64) -> Self {
        Self {
            envs: (0..copies)
                .map(|_| InspectionEnv::new(cfg.clone()))
                .collect(),
            base_seed,
            episodes: vec![0; copies],
        }
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    fn seed(&self, i: usize) -> u64 {
        self.base_seed
            .wrapping_add(self.episodes[i].wrapping_mul(self.envs.len() as u64))
            .wrapping_add(i as u64)
    }

    /// Reset every copy; observations into `obs` (copies × OBS_LEN).
    pub fn reset(&mut self, obs: &mut Vec<[f64; OBS_LEN]>) {
        obs.clear();
        for i in 0..self.envs.len() {
            self.episodes[i] = 0;
            let s = self.seed(i);
            obs.push(self.envs[i].reset(s));
        }
    }

    /// Step every copy with its action; observations and infos into the
    /// reused buffers.
    pub fn step(
        &mut self,
        actions: &[Action],
        obs: &mut Vec<[f64; OBS_LEN]>,
        infos: &mut Vec<StepInfo>,
    ) {
        obs.clear();
        infos.clear();
        for (i, a) in actions.iter().enumerate().take(self.envs.len()) {
            let (o, info) = self.envs[i].step(*a);
            infos.push(info);
            if info.terminated || info.truncated {
                self.episodes[i] += 1;
                let s = self.seed(i);
                obs.push(self.envs[i].reset(s));
            } else {
                obs.push(o);
            }
        }
    }
}

#[cfg(test)]
mod tests {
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
        let p0 = env.points_hill[0];
        env.step(Action::Discrete(13));
        assert!((env.points_hill[0] - p0).norm() > 1e-3);
        assert!((env.points_hill[0].norm() - INSPECTION_SPHERE_RADIUS_M).abs() < 1e-9);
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
                    assert_eq!(a.seen().iter().filter(|s| **s).count(), fleet);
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
}
