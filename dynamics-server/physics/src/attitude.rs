//! Rigid-body attitude: quaternion kinematics and Euler's equations, with
//! optional reaction wheels. The body attitude is propagated relative to an
//! inertial frame; the translational model supplies the Hill frame's
//! orientation, so `q_body_to_hill = q_inertial_to_hill ⊗ q_body_to_inertial`.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Principal-axis rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Rotates body vectors into the inertial frame.
    pub q_body_to_inertial: UnitQuaternion<f64>,
    /// Inertial angular velocity in body axes, rad/s.
    pub w_body_radps: Vector3<f64>,
    /// Principal moments of inertia, kg·m².
    pub inertia_kgm2: Vector3<f64>,
}

/// Reaction-wheel limits (one wheel per body axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelLimits {
    pub torque_max_nm: f64,
    pub wheel_inertia_kgm2: f64,
    pub wheel_speed_max_radps: f64,
    pub wheel_accel_max_radps2: f64,
}

/// Wheel angular momentum, body axes, N·m·s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wheels {
    pub h_wheel_nms: Vector3<f64>,
}

impl Wheels {
    pub fn speed_radps(&self, lim: &WheelLimits) -> Vector3<f64> {
        self.h_wheel_nms / lim.wheel_inertia_kgm2
    }

    /// Torque the wheels can actually put on the body for command `tau`:
    /// clamp per axis to the torque and wheel-acceleration limits, and give
    /// nothing on an axis whose wheel is saturated in the direction asked.
    pub fn achievable(&self, lim: &WheelLimits, tau_body_nm: &Vector3<f64>) -> Vector3<f64> {
        let t_max = lim
            .torque_max_nm
            .min(lim.wheel_accel_max_radps2 * lim.wheel_inertia_kgm2);
        let speed = self.speed_radps(lim);
        Vector3::from_fn(|k, _| {
            let t = tau_body_nm[k].clamp(-t_max, t_max);
            // Body torque +t spins the wheel by −t (ḣ_w = −τ).
            let wheel_dir = -t;
            if speed[k].abs() >= lim.wheel_speed_max_radps && wheel_dir * speed[k] > 0.0 {
                0.0
            } else if t.is_finite() {
                t
            } else {
                0.0
            }
        })
    }
}

/// q̇ = ½ q ⊗ (0, ω).
// Quaternion kinematics, Markley & Crassidis 2014 eq. 3.20.
fn q_dot(q: &Quaternion<f64>, w: &Vector3<f64>) -> Quaternion<f64> {
    q * Quaternion::from_parts(0.0, *w) * 0.5
}

/// J ω̇ = τ − ω × (Jω + h_w); ḣ_w = −τ.
// Euler's equations with reaction wheels, Markley & Crassidis 2014 eq. 3.147.
fn w_dot(
    j: &Vector3<f64>,
    w: &Vector3<f64>,
    h_w: &Vector3<f64>,
    tau: &Vector3<f64>,
) -> Vector3<f64> {
    let jw = j.component_mul(w);
    (tau - w.cross(&(jw + h_w))).component_div(j)
}

impl RigidBody {
    pub fn new(
        q_body_to_inertial: UnitQuaternion<f64>,
        w_body_radps: Vector3<f64>,
        inertia_kgm2: Vector3<f64>,
    ) -> Self {
        Self {
            q_body_to_inertial,
            w_body_radps,
            inertia_kgm2,
        }
    }

    /// Advance by `dt` with constant body torque `tau` (already achievable)
    /// using RK4; the quaternion is renormalised after the step.
    // Runge–Kutta 4th order on (q, ω, h_w).
    pub fn step(&mut self, wheels: &mut Wheels, tau_body_nm: &Vector3<f64>, dt: f64) {
        let j = self.inertia_kgm2;
        let q0 = *self.q_body_to_inertial.quaternion();
        let w0 = self.w_body_radps;
        let h0 = wheels.h_wheel_nms;
        let tau = *tau_body_nm;
        let f = |q: &Quaternion<f64>, w: &Vector3<f64>, h: &Vector3<f64>| {
            (q_dot(q, w), w_dot(&j, w, h, &tau))
        };
        let dh = -tau;
        let (k1q, k1w) = f(&q0, &w0, &h0);
        let (k2q, k2w) = f(
            &(q0 + k1q * (dt / 2.0)),
            &(w0 + k1w * (dt / 2.0)),
            &(h0 + dh * (dt / 2.0)),
        );
        let (k3q, k3w) = f(
            &(q0 + k2q * (dt / 2.0)),
            &(w0 + k2w * (dt / 2.0)),
            &(h0 + dh * (dt / 2.0)),
        );
        let (k4q, k4w) = f(&(q0 + k3q * dt), &(w0 + k3w * dt), &(h0 + dh * dt));
        let q = q0 + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (dt / 6.0);
        self.w_body_radps = w0 + (k1w + k2w * 2.0 + k3w * 2.0 + k4w) * (dt / 6.0);
        self.q_body_to_inertial = UnitQuaternion::new_normalize(q);
        wheels.h_wheel_nms = h0 + dh * dt;
    }

    /// Rotational kinetic energy ½ ωᵀJω, J.
    pub fn energy_j(&self) -> f64 {
        0.5 * self
            .w_body_radps
            .dot(&self.inertia_kgm2.component_mul(&self.w_body_radps))
    }

    /// Body angular momentum resolved in the inertial frame, N·m·s.
    pub fn momentum_inertial(&self, wheels: &Wheels) -> Vector3<f64> {
        self.q_body_to_inertial
            * (self.inertia_kgm2.component_mul(&self.w_body_radps) + wheels.h_wheel_nms)
    }
}

/// Quaternion to wire order (w, x, y, z).
pub fn q_to_wire(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Quaternion from wire order (w, x, y, z); `None` if it is not finite or
/// too far from unit norm to be a rotation.
pub fn q_from_wire(q: &[f64; 4]) -> Option<UnitQuaternion<f64>> {
    let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = quat.norm();
    if !n.is_finite() || !(0.5..2.0).contains(&n) {
        return None;
    }
    Some(UnitQuaternion::new_normalize(quat))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constants::*;

    fn limits() -> WheelLimits {
        WheelLimits {
            torque_max_nm: TORQUE_MAX_NM,
            wheel_inertia_kgm2: WHEEL_INERTIA_KGM2,
            wheel_speed_max_radps: WHEEL_SPEED_MAX_RADPS,
            wheel_accel_max_radps2: WHEEL_ACCEL_MAX_RADPS2,
        }
    }

    #[test]
    fn constant_rate_kinematics_match_known_rotation() {
        // Symmetric body, no torque: ω stays constant, q(t) = q0 ⊗ exp(ωt/2).
        let axis = Vector3::new(1.0, 2.0, -0.5).normalize();
        let w = axis * 0.03;
        let mut b = RigidBody::new(
            UnitQuaternion::identity(),
            w,
            Vector3::repeat(DEPUTY_INERTIA_KGM2),
        );
        let mut wheels = Wheels::default();
        for _ in 0..1000 {
            b.step(&mut wheels, &Vector3::zeros(), 0.1);
        }
        let expected = UnitQuaternion::from_scaled_axis(w * 100.0);
        assert!(b.q_body_to_inertial.angle_to(&expected) < 1e-9);
        // A body x axis rotated 90° about z lands on y.
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        assert!((q * Vector3::x() - Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn torque_free_tumble_conserves_momentum_and_energy() {
        let j = Vector3::from(CHIEF_INERTIA_KGM2);
        // Near the intermediate axis: chaotic (Dzhanibekov) motion.
        let mut b = RigidBody::new(
            UnitQuaternion::identity(),
            Vector3::new(0.001, 0.02, 0.001),
            j,
        );
        let mut wheels = Wheels::default();
        let (e0, h0) = (b.energy_j(), b.momentum_inertial(&wheels));
        let mut flipped = false;
        for _ in 0..60_000 {
            b.step(&mut wheels, &Vector3::zeros(), 0.1);
            flipped |= b.w_body_radps[1] < 0.0;
        }
        assert!(((b.energy_j() - e0) / e0).abs() < 1e-8, "energy drift");
        assert!(
            (b.momentum_inertial(&wheels) - h0).norm() / h0.norm() < 1e-8,
            "momentum drift"
        );
        assert!(flipped, "intermediate-axis spin should flip");
    }

    #[test]
    fn wheel_torque_conserves_total_momentum_and_respects_limits() {
        let lim = limits();
        let mut b = RigidBody::new(
            UnitQuaternion::identity(),
            Vector3::zeros(),
            Vector3::repeat(DEPUTY_INERTIA_KGM2),
        );
        let mut wheels = Wheels::default();
        let tau = wheels.achievable(&lim, &Vector3::new(1.0, -1.0, 5e-4));
        assert_eq!(tau, Vector3::new(TORQUE_MAX_NM, -TORQUE_MAX_NM, 5e-4));
        for _ in 0..100 {
            b.step(&mut wheels, &tau, 0.1);
        }
        // Angular acceleration 1e-3 / 0.0573 = 0.017453 rad/s² for 10 s.
        assert!(
            (b.w_body_radps[0] - 0.17453).abs() < 1e-4,
            "{}",
            b.w_body_radps[0]
        );
        assert!(b.momentum_inertial(&wheels).norm() < 1e-12);
        // A saturated wheel gives no more torque in its direction.
        let sat = Wheels {
            h_wheel_nms: Vector3::new(-WHEEL_SPEED_MAX_RADPS * WHEEL_INERTIA_KGM2, 0.0, 0.0),
        };
        assert_eq!(sat.achievable(&lim, &Vector3::new(1.0, 0.0, 0.0))[0], 0.0);
        assert_eq!(
            sat.achievable(&lim, &Vector3::new(-1.0, 0.0, 0.0))[0],
            -TORQUE_MAX_NM
        );
        assert_eq!(
            wheels.achievable(&lim, &Vector3::new(f64::NAN, 0.0, 0.0))[0],
            0.0
        );
    }

    #[test]
    fn wire_quaternions_are_validated() {
        assert!(q_from_wire(&[1.0, 0.0, 0.0, 0.0]).is_some());
        assert!(q_from_wire(&[0.0, 0.0, 0.0, 0.0]).is_none());
        assert!(q_from_wire(&[f64::NAN, 0.0, 0.0, 0.0]).is_none());
        let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        assert!(q_from_wire(&q_to_wire(&q)).unwrap().angle_to(&q) < 1e-15);
    }
}
