//! Attitude kinematics shared by the torque-channel constraints.
//!
//! For a body axis e (a = R·e in Hill's frame, R = body → Hill) and a
//! target direction d in Hill's frame turning at ω_d:
//!
//! * ω_rel = ω − Rᵀ·Ω (body rate relative to Hill, Ω = n ẑ), ω_h = R·ω_rel
//! * ω̇_rel = J⁻¹(τ − ω × (Jω + h_w)) + ω_rel × RᵀΩ
//! * ȧ = ω_h × a, ä = (R·ω̇_rel) × a + ω_h × (ω_h × a)
//! * ḋ = ω_d × d, d̈ = ω_d × (ω_d × d)
//!
//! so g(a·d) has second derivative linear in the torque τ: the constraints
//! on pointing are of relative degree 2, enforced as high-order CBFs
//! (Xiao & Belta 2019): ψ = ḣ + k₁h ≥ 0 kept by ψ̇ + k₂ψ ≥ 0.

use crate::state::{Model, RtaState};
use nalgebra::Vector3;

/// Body rate relative to Hill's frame (body axes) and the drift of its derivative.
pub fn relative_rate(s: &RtaState, m: &Model) -> (Vector3<f64>, Vector3<f64>) {
    let omega_body = s.q_body_to_hill.inverse() * Vector3::new(0.0, 0.0, m.n);
    let w = s.w_body_radps;
    let w_rel = w - omega_body;
    let jw = m.inertia_kgm2.component_mul(&w);
    // Euler's equations with wheels (Markley & Crassidis eq. 3.147) plus the rotating-frame term.
    let drift =
        (-w.cross(&(jw + s.h_wheel_nms))).component_div(&m.inertia_kgm2) + w_rel.cross(&omega_body);
    (w_rel, drift)
}

/// h = σ·(a·d − c), its first derivative, the torque-free part of its
/// second derivative, and the torque coefficients of the second derivative.
pub fn axis_terms(
    s: &RtaState,
    m: &Model,
    axis_body: &Vector3<f64>,
    d: &Vector3<f64>,
    w_d: &Vector3<f64>,
    c: f64,
    sigma: f64,
) -> (f64, f64, f64, Vector3<f64>) {
    let r = s.q_body_to_hill;
    let a = r * axis_body;
    let (w_rel, drift) = relative_rate(s, m);
    let w_h = r * w_rel;
    let a_dot = w_h.cross(&a);
    let d_dot = w_d.cross(d);
    let d_ddot = w_d.cross(&d_dot);
    let k = r.inverse() * a.cross(d);
    let h = sigma * (a.dot(d) - c);
    let h_dot = sigma * (a_dot.dot(d) + a.dot(&d_dot));
    let h_ddot_drift = sigma
        * (drift.dot(&k) + w_h.cross(&a_dot).dot(d) + 2.0 * a_dot.dot(&d_dot) + a.dot(&d_ddot));
    let lg = k.component_div(&m.inertia_kgm2) * sigma;
    (h, h_dot, h_ddot_drift, lg)
}

/// The high-order CBF row ḧ + (k₁+k₂)ḣ + k₁k₂h ≥ 0 from [`axis_terms`].
pub fn hocbf_row(
    index: usize,
    terms: (f64, f64, f64, Vector3<f64>),
    k1: f64,
    k2: f64,
    phi: f64,
) -> crate::barrier::Row {
    let (h, h_dot, h_ddot_drift, lg) = terms;
    crate::barrier::Row {
        constraint: index,
        peer: None,
        h,
        phi,
        lf: h_ddot_drift + (k1 + k2) * h_dot + k1 * k2 * h,
        lg,
        alpha: 0.0,
    }
}

/// The sun direction at `steps` times over the next `horizon_s` (it turns at −n about ẑ),
/// with the sample spacing.
pub fn sun_over_horizon(
    s: &RtaState,
    m: &Model,
    horizon_s: f64,
    steps: usize,
) -> impl Iterator<Item = (f64, Vector3<f64>)> {
    let dt = horizon_s / steps as f64;
    let (n, sun) = (m.n, s.sun_hill);
    (0..steps).map(move |k| {
        (
            dt,
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -n * dt * k as f64) * sun,
        )
    })
}

/// The attitude pointing law: turn a body axis onto a (moving) Hill
/// direction within the body-rate and torque limits. The deputy's camera
/// pointing flies it, and so do the RTA's attitude backups.
///
/// Outer loop: desired rate relative to Hill's frame proportional to the
/// pointing error (about the error axis), plus the target's rate as
/// feed-forward, capped below the body-rate limit. Inner loop: torque
/// proportional to the rate error times inertia, with gyroscopic
/// compensation, saturated per axis.
#[derive(Debug, Clone)]
pub struct PointingLaw {
    pub inertia_kgm2: Vector3<f64>,
    pub wheel_inertia_kgm2: f64,
    pub torque_max_nm: f64,
    pub rate_max_radps: f64,
    pub pointing_gain_per_s: f64,
    pub rate_gain_per_s: f64,
    /// Hill frame's inertial rate (≈ n ẑ), Hill axes.
    pub w_hill_radps: Vector3<f64>,
}

impl PointingLaw {
    /// Body torque turning `axis_body` onto the unit Hill direction
    /// `target_hill`, which turns at `target_rate_hill`, from attitude `q`
    /// (body → Hill), inertial body rate `w` and wheel momentum `h_w`.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::{model, state};
    use halo_physics::attitude::{RigidBody, Wheels};
    use nalgebra::UnitQuaternion;

    /// The geometry of the test: body +x against a sun direction turning at −n.
    struct Probe {
        axis: Vector3<f64>,
        d0: Vector3<f64>,
        w_d: Vector3<f64>,
    }

    /// h(t) of (a·d − 0.3) along the true attitude dynamics with constant τ.
    fn h_along(
        q0: UnitQuaternion<f64>,
        w0: Vector3<f64>,
        tau: Vector3<f64>,
        t: f64,
        m: &Model,
        p: &Probe,
    ) -> f64 {
        // Inertial frame = Hill at t = 0; Hill turns at n about z.
        let mut body = RigidBody::new(q0, w0, m.inertia_kgm2);
        let mut wheels = Wheels::default();
        let steps = 200;
        let h = t / steps as f64;
        for _ in 0..steps {
            body.step(&mut wheels, &tau, h);
        }
        let hill_to_inertial = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), m.n * t);
        let q_body_to_hill = hill_to_inertial.inverse() * body.q_body_to_inertial;
        let d = UnitQuaternion::from_scaled_axis(p.w_d * t) * p.d0;
        (q_body_to_hill * p.axis).dot(&d) - 0.3
    }

    #[test]
    fn derivatives_match_finite_differences_of_the_true_motion() {
        let m = model();
        let q0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 0.9);
        let w0 = Vector3::new(0.01, -0.02, 0.015);
        let tau = Vector3::new(4e-4, -7e-4, 2e-4);
        let axis = Vector3::x();
        let d0 = Vector3::new(0.6, -0.8, 0.0);
        let w_d = Vector3::new(0.0, 0.0, -m.n);
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        s.q_body_to_hill = q0;
        s.w_body_radps = w0;
        let (h, hd, hdd_drift, lg) = axis_terms(&s, &m, &axis, &d0, &w_d, 0.3, 1.0);
        let eps = 0.05;
        let probe = Probe { axis, d0, w_d };
        let hp = h_along(q0, w0, tau, eps, &m, &probe);
        let hpp = h_along(q0, w0, tau, 2.0 * eps, &m, &probe);
        assert!((h - (q0 * axis).dot(&d0) + 0.3).abs() < 1e-12);
        // Forward second-order differences.
        let hd_fd = (-3.0 * h + 4.0 * hp - hpp) / (2.0 * eps);
        let hdd_fd = (h - 2.0 * hp + hpp) / (eps * eps);
        assert!((hd - hd_fd).abs() < 1e-5, "ḣ {hd} vs {hd_fd}");
        let hdd = hdd_drift + lg.dot(&tau);
        assert!(
            (hdd - hdd_fd).abs() < 2e-4 * (1.0 + hdd.abs()) + 1e-5,
            "ḧ {hdd} vs {hdd_fd}"
        );
    }
}
