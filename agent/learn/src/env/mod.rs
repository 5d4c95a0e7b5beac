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

mod cluster;
mod multi;
#[cfg(test)]
mod tests;
mod vec;

use crate::rta_in_loop::filter_in_loop;
use halo_physics::attitude::{RigidBody, Wheels};
use halo_physics::chief::{initial_body, TumbleMode};
use halo_physics::constants::*;
use halo_physics::cwh::{CwhStep, State6};
use halo_physics::inspection::{Camera, Points, Seen};
use halo_physics::random::unit_z_phi;
use halo_physics::sun::sun_hill;
use halo_rta::Model;
use halo_rta::{Rta, RtaError};
pub use multi::MultiInspectionEnv;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
pub use vec::VecEnv;

/// Observation length: r/100 m (3), v/0.5 m/s (3), sun unit vector x, y
/// (2), fraction of points seen (1), unit vector from the chief's centre to
/// the nearest cluster of lit points not yet seen (3, zeros if none; the
/// reference's k-means feature, [`cluster`]), ‖r‖/100 (1).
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
    points: Points,
    seen: Seen,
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

/// Hill's frame at `t_s` from the inertial frame it matched at t = 0: it
/// turns at the mean motion n about ẑ, the orbit normal (reference §1–2).
fn q_hill_to_inertial(t_s: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), MEAN_MOTION_RADPS * t_s)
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
        let points = Points::new(INSPECTION_POINTS, INSPECTION_SPHERE_RADIUS_M);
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
            seen: Seen::new(points.len()),
            points,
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
        self.seen.clear();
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
        self.seen.clear();
        self.inspect();
        self.observe()
    }

    /// Move the chief's attitude on to the current time, after a step.
    /// The two static modes have closed forms: fixed in Hill's frame, the
    /// body turns at n about the orbit normal (its major axis, an exact
    /// torque-free spin: body = Hill = Rz(n·t) from inertial); fixed
    /// inertially, it does not turn. The tumbles are integrated torque-free
    /// in 1 s sub-steps.
    fn advance_chief(&mut self) {
        match self.cfg.tumble {
            TumbleMode::StaticInertial => {}
            TumbleMode::StaticHill => {
                self.chief.q_body_to_inertial = q_hill_to_inertial(self.t_s());
            }
            TumbleMode::Spin | TumbleMode::Stable | TumbleMode::Chaotic => {
                let mut no_wheels = Wheels::default();
                let sub = self.cfg.step_s.ceil().max(1.0) as usize;
                let h = self.cfg.step_s / sub as f64;
                for _ in 0..sub {
                    self.chief.step(&mut no_wheels, &Vector3::zeros(), h);
                }
            }
        }
    }

    /// Chief body → Hill at the current time.
    fn update_points(&mut self) {
        let q_inertial_to_hill = q_hill_to_inertial(self.t_s()).inverse();
        self.points
            .orient(&(q_inertial_to_hill * self.chief.q_body_to_inertial));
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
        self.points
            .inspect(&mut self.seen, &self.camera, &r, &boresight, &sun, |_| {})
    }

    /// The points not yet seen that are lit now, in Hill's frame.
    pub fn lit_unseen(&self) -> Vec<Vector3<f64>> {
        let sun = self.sun();
        self.points
            .hill()
            .iter()
            .zip(self.seen.flags())
            .filter(|(p, s)| !**s && p.dot(&sun) > 0.0)
            .map(|(p, _)| *p)
            .collect()
    }

    /// The observation (see [`OBS_LEN`]).
    pub fn observe(&self) -> [f64; OBS_LEN] {
        let r = self.x.fixed_rows::<3>(0).into_owned();
        let v = self.x.fixed_rows::<3>(3).into_owned();
        let sun = self.sun();
        let to_unseen = cluster::nearest_cluster_direction(&self.lit_unseen(), &r);
        [
            r.x / 100.0,
            r.y / 100.0,
            r.z / 100.0,
            v.x / 0.5,
            v.y / 0.5,
            v.z / 0.5,
            sun.x,
            sun.y,
            self.seen.fraction(),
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
                points_seen: self.seen.count() as u32,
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
        self.steps += 1;
        self.advance_chief();
        self.update_points();
        let new = self.inspect();
        let d = self.x.fixed_rows::<3>(0).norm();
        let outcome = if d < self.cfg.crash_radius_m {
            Outcome::Crash
        } else if d > self.cfg.bounds_m {
            Outcome::OutOfBounds
        } else if self.seen.count() >= self.cfg.success_points {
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
            points_seen: self.seen.count() as u32,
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
        self.seen.count() as u32
    }

    /// Which points have been seen (by this deputy, or shared into it).
    pub fn seen(&self) -> &Seen {
        &self.seen
    }

    /// Mark the points `seen` by others as seen here too, without reward:
    /// the coverage a fleet shares.
    pub fn share_seen(&mut self, seen: &Seen) {
        self.seen.merge(seen);
    }
}
