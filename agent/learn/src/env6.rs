//! The 6-DOF inspection task (`inspection-6dof`): the translational task
//! of [`InspectionEnv`] plus the deputy's attitude. The camera is body +x
//! with a 60° field of view (reference §4), so the policy must point it;
//! reaction wheels give up to τ_max = 1 mN·m per axis.
//!
//! * **Action** [`Action6`]: the translational [`Action`] plus a torque
//!   command in [−1, 1]³ × τ_max, through the wheels' torque, acceleration
//!   and speed limits, integrated by RK4 in 0.25 s sub-steps.
//! * **Observation** ([`OBS6_LEN`]): the translational observation, the
//!   boresight in Hill's frame, the direction to the chief in body axes,
//!   and the body rate (/2°/s).
//! * **Reward**: the reference reward (points seen by the body camera, Δv,
//!   success, crash) − `rate_penalty` per step with any body-rate axis above
//!   2°/s (the angular-velocity limit, counted in `rate_exceedances`).

use crate::env::{Action, InspectionConfig, InspectionEnv, StepInfo, OBS_LEN};
use halo_physics::attitude::{RigidBody, WheelLimits, Wheels};
use halo_physics::constants::*;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub const OBS6_LEN: usize = OBS_LEN + 9;
/// Attitude RK4 sub-step, s.
const ATTITUDE_STEP_S: f64 = 0.25;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action6 {
    pub thrust: Action,
    /// Per axis, × τ_max (clamped to [−1, 1]; non-finite → 0).
    pub torque: [f64; 3],
}

#[derive(Debug)]
pub struct Inspection6Env {
    inner: InspectionEnv,
    body: RigidBody,
    wheels: Wheels,
    limits: WheelLimits,
    pub rate_penalty: f64,
    pub rate_exceedances: u32,
}

impl Inspection6Env {
    pub fn new(cfg: InspectionConfig) -> Self {
        Self {
            inner: InspectionEnv::new(cfg),
            body: RigidBody::new(
                UnitQuaternion::identity(),
                Vector3::zeros(),
                Vector3::repeat(DEPUTY_INERTIA_KGM2),
            ),
            wheels: Wheels::default(),
            limits: WheelLimits {
                torque_max_nm: TORQUE_MAX_NM,
                wheel_inertia_kgm2: WHEEL_INERTIA_KGM2,
                wheel_speed_max_radps: WHEEL_SPEED_MAX_RADPS,
                wheel_accel_max_radps2: WHEEL_ACCEL_MAX_RADPS2,
            },
            rate_penalty: 0.01,
            rate_exceedances: 0,
        }
    }

    /// Put RTA set `set` in the loop of the thrust ([`InspectionEnv::with_rta`]).
    pub fn with_rta(mut self, set: &str, rta_weight: f64) -> Result<Self, halo_rta::RtaError> {
        self.inner = self.inner.with_rta(set, rta_weight)?;
        Ok(self)
    }

    pub fn translational(&self) -> &InspectionEnv {
        &self.inner
    }

    /// Camera boresight (body +x) in Hill's frame at time `t_s`; Hill turns
    /// at n about ẑ, so inertial → Hill is a rotation by −n·t.
    pub fn boresight_hill(&self, t_s: f64) -> Vector3<f64> {
        let q_inertial_to_hill =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -MEAN_MOTION_RADPS * t_s);
        q_inertial_to_hill * self.body.q_body_to_inertial * Vector3::x()
    }

    fn observe(&self, base: [f64; OBS_LEN]) -> [f64; OBS6_LEN] {
        let t = self.inner.t_s();
        let b = self.boresight_hill(t);
        let r = self.inner.state().fixed_rows::<3>(0).into_owned();
        let q_inertial_to_hill =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -MEAN_MOTION_RADPS * t);
        let q_body_to_hill = q_inertial_to_hill * self.body.q_body_to_inertial;
        let to_chief_body = if r.norm() > 0.0 {
            q_body_to_hill.inverse() * (-r / r.norm())
        } else {
            Vector3::zeros()
        };
        let w = self.body.w_body_radps / BODY_RATE_MAX_RADPS;
        let mut o = [0.0; OBS6_LEN];
        o[..OBS_LEN].copy_from_slice(&base);
        o[OBS_LEN..].copy_from_slice(&[
            b.x,
            b.y,
            b.z,
            to_chief_body.x,
            to_chief_body.y,
            to_chief_body.z,
            w.x,
            w.y,
            w.z,
        ]);
        o
    }

    /// Start an episode: the translational start of [`InspectionEnv::reset`]
    /// and a uniformly random attitude at rest; same seed, same episode.
    pub fn reset(&mut self, seed: u64) -> [f64; OBS6_LEN] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d0f);
        // Uniform random rotation (Shoemake 1992).
        let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
        let tau = std::f64::consts::TAU;
        let q = nalgebra::Quaternion::new(
            (1.0 - u1).sqrt() * (tau * u2).sin(),
            (1.0 - u1).sqrt() * (tau * u2).cos(),
            u1.sqrt() * (tau * u3).sin(),
            u1.sqrt() * (tau * u3).cos(),
        );
        self.body.q_body_to_inertial = UnitQuaternion::new_normalize(q);
        self.body.w_body_radps = Vector3::zeros();
        self.wheels = Wheels::default();
        self.rate_exceedances = 0;
        self.inner
            .set_boresight_hill(Some(self.boresight_hill(0.0)));
        let base = self.inner.reset(seed);
        self.observe(base)
    }

    /// One policy step: attitude first (so the camera looks where the
    /// deputy points at the end of the step), then translation and camera.
    pub fn step(&mut self, a: Action6) -> ([f64; OBS6_LEN], StepInfo) {
        let tau_cmd = Vector3::from(a.torque).map(|x| {
            if x.is_finite() {
                x.clamp(-1.0, 1.0) * TORQUE_MAX_NM
            } else {
                0.0
            }
        });
        let step_s = self.inner.config().step_s;
        let sub = (step_s / ATTITUDE_STEP_S).ceil().max(1.0) as usize;
        let h = step_s / sub as f64;
        for _ in 0..sub {
            let tau = self.wheels.achievable(&self.limits, &tau_cmd);
            self.body.step(&mut self.wheels, &tau, h);
        }
        let t_next = self.inner.t_s() + step_s;
        self.inner
            .set_boresight_hill(Some(self.boresight_hill(t_next)));
        let (base, mut info) = self.inner.step(a.thrust);
        if self.body.w_body_radps.amax() > BODY_RATE_MAX_RADPS {
            self.rate_exceedances += 1;
            info.reward -= self.rate_penalty;
        }
        (self.observe(base), info)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_physics::cwh::State6;

    const COAST: Action = Action::Discrete(13);

    #[test]
    fn the_camera_sees_only_where_the_body_points() {
        let mut env = Inspection6Env::new(InspectionConfig::default());
        env.reset(3);
        // From 60 m out on x with the sun behind the deputy (θ = 0: ŝ = x̂).
        let x = State6::new(60.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        // Pointing away from the chief (+x): nothing is seen in a step.
        env.body.q_body_to_inertial = UnitQuaternion::identity();
        env.inner.set_boresight_hill(Some(env.boresight_hill(0.0)));
        env.inner.reset_to(x, 0.0);
        assert_eq!(env.inner.seen().count(), 0);
        // Pointing at the chief (−x, a half turn about z; Hill = inertial at t = 0):
        // the lit cap in view is seen, as in the translational task.
        env.body.q_body_to_inertial =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        env.inner.set_boresight_hill(Some(env.boresight_hill(0.0)));
        env.inner.reset_to(x, 0.0);
        let six = env.inner.seen().count();
        let mut trans = InspectionEnv::new(InspectionConfig::default());
        trans.reset_to(x, 0.0);
        let three = trans.seen().count();
        assert!(six > 0);
        assert_eq!(six, three);
    }

    #[test]
    fn full_torque_spins_past_the_rate_limit_and_is_penalised_and_seeded_episodes_repeat() {
        let mut env = Inspection6Env::new(InspectionConfig::default());
        let o1 = env.reset(9);
        let a = Action6 {
            thrust: COAST,
            torque: [0.0, 0.0, 1.0],
        };
        let (_, i1) = env.step(a);
        // 10 s at 1 mN·m on 0.0573 kg·m²: ω = τt/J ≈ 0.175 rad/s > 2°/s.
        let w = env.body.w_body_radps.z;
        assert!(
            (w - TORQUE_MAX_NM * 10.0 / DEPUTY_INERTIA_KGM2).abs() < 1e-9,
            "{w}"
        );
        assert_eq!(env.rate_exceedances, 1);
        // The wheel took the opposite momentum: total body + wheel momentum is zero.
        assert!((DEPUTY_INERTIA_KGM2 * w + env.wheels.h_wheel_nms.z).abs() < 1e-12);
        let mut again = Inspection6Env::new(InspectionConfig::default());
        assert_eq!(again.reset(9), o1);
        let (_, i2) = again.step(a);
        assert_eq!(i1, i2);
        assert!(i1.reward <= -env.rate_penalty + 0.01 * i1.new_points as f64 + 1e-12);
    }
}
