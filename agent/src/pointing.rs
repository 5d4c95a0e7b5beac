//! Attitude control that keeps the camera boresight (body +x) on the
//! chief, within the body-rate and torque limits.
//!
//! Outer loop: desired rate relative to Hill's frame proportional to the
//! pointing error (about the error axis), plus the line-of-sight rate
//! feed-forward, capped below the body-rate limit. Inner loop: torque
//! proportional to the rate error times inertia, with gyroscopic
//! compensation, saturated per axis.

use crate::observation::Observation;
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub struct Pointing {
    pub inertia_kgm2: Vector3<f64>,
    pub wheel_inertia_kgm2: f64,
    pub torque_max_nm: f64,
    pub rate_max_radps: f64,
    pub pointing_gain_per_s: f64,
    pub rate_gain_per_s: f64,
    /// Hill frame's inertial rate (≈ n ẑ), Hill axes.
    pub w_hill_radps: Vector3<f64>,
}

impl Pointing {
    /// Body torque that points body +x (the camera) at the chief.
    pub fn torque(&self, obs: &Observation) -> Vector3<f64> {
        let r = obs.r_hill_m;
        let rn = r.norm();
        if rn < 1e-6 {
            return Vector3::zeros();
        }
        // Line-of-sight rate of r̂ in Hill's frame: (r × v)/‖r‖².
        let w_los = r.cross(&obs.v_hill_mps) / (rn * rn);
        self.point_axis(obs, &Vector3::x(), &(-r / rn), &w_los)
    }

    /// Body torque that turns body axis `axis_body` onto the unit Hill
    /// direction `target_hill`, which itself turns at `target_rate_hill`.
    pub fn point_axis(
        &self,
        obs: &Observation,
        axis_body: &Vector3<f64>,
        target_hill: &Vector3<f64>,
        target_rate_hill: &Vector3<f64>,
    ) -> Vector3<f64> {
        let h_w = obs.wheel_speed_radps * self.wheel_inertia_kgm2;
        self.point(
            &obs.q_body_to_hill,
            &obs.w_body_radps,
            &h_w,
            axis_body,
            target_hill,
            target_rate_hill,
        )
    }

    /// The pointing law on raw attitude state (also the RTA's attitude backup).
    pub fn point(
        &self,
        q: &nalgebra::UnitQuaternion<f64>,
        w: &Vector3<f64>,
        h_w: &Vector3<f64>,
        axis_body: &Vector3<f64>,
        target_hill: &Vector3<f64>,
        target_rate_hill: &Vector3<f64>,
    ) -> Vector3<f64> {
        let b_hill = q * axis_body;
        let axis = b_hill.cross(target_hill);
        let s = axis.norm();
        let c = b_hill.dot(target_hill);
        let angle = s.atan2(c);
        let e_axis = if s > 1e-9 {
            axis / s
        } else if c < 0.0 {
            // 180° off: any axis perpendicular to the pointed one.
            (q * axis_body.cross(&Vector3::new(axis_body[1], axis_body[2], axis_body[0])))
                .normalize()
        } else {
            Vector3::zeros()
        };
        let mut w_rel = e_axis * (self.pointing_gain_per_s * angle) + target_rate_hill;
        let cap = 0.7 * self.rate_max_radps;
        if w_rel.norm() > cap {
            w_rel *= cap / w_rel.norm();
        }
        // Desired inertial body rate, body axes.
        let w_des = q.inverse() * (w_rel + self.w_hill_radps);
        let jw = self.inertia_kgm2.component_mul(w);
        // J k (ω_des − ω) + ω × (Jω + h_w): rate loop with gyroscopic compensation.
        let tau = self.inertia_kgm2.component_mul(&(w_des - w)) * self.rate_gain_per_s
            + w.cross(&(jw + h_w));
        tau.map(|t| t.clamp(-self.torque_max_nm, self.torque_max_nm))
    }
}
