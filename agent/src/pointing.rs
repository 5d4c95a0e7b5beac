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
    /// Body torque that points body +x at the chief.
    pub fn torque(&self, obs: &Observation) -> Vector3<f64> {
        let r = obs.r_hill_m;
        let rn = r.norm();
        if rn < 1e-6 {
            return Vector3::zeros();
        }
        let b_des_hill = -r / rn;
        let q = obs.q_body_to_hill;
        let b_hill = q * Vector3::x();
        let axis = b_hill.cross(&b_des_hill);
        let s = axis.norm();
        let c = b_hill.dot(&b_des_hill);
        let angle = s.atan2(c);
        let e_axis = if s > 1e-9 {
            axis / s
        } else if c < 0.0 {
            // 180° off: any axis perpendicular to the boresight.
            q * Vector3::z()
        } else {
            Vector3::zeros()
        };
        // Line-of-sight rate of r̂ in Hill's frame: (r × v)/‖r‖².
        let w_los = r.cross(&obs.v_hill_mps) / (rn * rn);
        let mut w_rel = e_axis * (self.pointing_gain_per_s * angle) + w_los;
        let cap = 0.7 * self.rate_max_radps;
        if w_rel.norm() > cap {
            w_rel *= cap / w_rel.norm();
        }
        // Desired inertial body rate, body axes.
        let w_des = q.inverse() * (w_rel + self.w_hill_radps);
        let w = obs.w_body_radps;
        let h_w = obs.wheel_speed_radps * self.wheel_inertia_kgm2;
        let jw = self.inertia_kgm2.component_mul(&w);
        // J k (ω_des − ω) + ω × (Jω + h_w): rate loop with gyroscopic compensation.
        let tau = self.inertia_kgm2.component_mul(&(w_des - w)) * self.rate_gain_per_s
            + w.cross(&(jw + h_w));
        tau.map(|t| t.clamp(-self.torque_max_nm, self.torque_max_nm))
    }
}
