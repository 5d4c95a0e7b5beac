//! Constraint 14, angular-velocity limits: |ω_rel,k| ≤ ω_max on each body
//! axis (2°/s), ω_rel the body rate relative to Hill's frame.
//!
//! h_k = ω_max² − ω_rel,k²; ḣ_k = −2ω_rel,k·(J⁻¹τ + drift)_k: relative
//! degree 1 in torque, one row per axis.

use crate::attitude::relative_rate;
use crate::constraint::{alpha_of, gains, Barrier, Channel, Hardness, Model, Param, Row, RtaState};
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub struct AngularVelocity {
    params: [Param; 5],
}

impl AngularVelocity {
    pub fn new(w_max: f64) -> Self {
        let [c1, c3, bias] = gains(0.5, 0.0, 0.0);
        Self {
            params: [
                c1,
                c3,
                bias,
                Param::new("w_max_radps", "rad/s", w_max, 1e-4, 1.0, "largest body rate about each body axis, relative to Hill's frame"),
                Param::new("margin", "fraction", 0.1, 0.0, 0.5, "the barrier keeps this fraction below w_max_radps (absorbs the 1 s hold of each torque)"),
            ],
        }
    }
}

impl Barrier for AngularVelocity {
    fn name(&self) -> &'static str {
        "angular_velocity"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Soft
    }
    fn channel(&self) -> Channel {
        Channel::Torque
    }
    fn help(&self) -> &'static str {
        "Keeps the body rate about each body axis (relative to Hill's frame) within ±w_max_radps, against aggressive \
         slews. Enforced on the reaction-wheel torque. Soft."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let w_max = self.params[3].value;
        let w_keep = w_max * (1.0 - self.params[4].value);
        let (alpha, bias) = alpha_of(&self.params);
        let (w_rel, drift) = relative_rate(s, m);
        for k in 0..3 {
            let phi = w_max * w_max - w_rel[k] * w_rel[k];
            let h = w_keep * w_keep - w_rel[k] * w_rel[k] + bias;
            let mut lg = Vector3::zeros();
            lg[k] = -2.0 * w_rel[k] / m.inertia_kgm2[k];
            // The reference's −0.01 offset below the boundary is in m²/s²-sized units;
            // here h is ~1e-3 rad²/s², so only the 10× steeper branch is kept.
            let a = if h < 0.0 {
                10.0 * (alpha.c1 * h + alpha.c3 * h * h * h)
            } else {
                alpha.eval(h)
            };
            out.push(Row {
                constraint: index,
                peer: None,
                h,
                phi,
                lf: -2.0 * w_rel[k] * drift[k],
                lg,
                alpha: a,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::test_support::{model, state};
    use halo_physics::attitude::{RigidBody, Wheels};
    use nalgebra::UnitQuaternion;

    #[test]
    fn h_at_known_states_and_derivative_matches_the_true_motion() {
        let m = model();
        let c = AngularVelocity::new(0.034907);
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        // At rest in Hill's frame: the body turns at n about z inertially, ω_rel = 0.
        s.w_body_radps = Vector3::new(0.0, 0.0, m.n);
        let mut rows = Vec::new();
        c.rows(0, &s, &m, &mut rows);
        assert_eq!(rows.len(), 3);
        let keep = 0.034907 * 0.9;
        assert!((rows[0].h - keep * keep).abs() < 1e-15);
        assert!((rows[0].phi - 0.034907f64.powi(2)).abs() < 1e-15);
        // ḣ from the row vs a finite difference along the rigid-body dynamics.
        let q0 = UnitQuaternion::from_euler_angles(0.2, 0.4, -0.3);
        let w_rel = Vector3::new(0.02, -0.01, 0.015);
        s.q_body_to_hill = q0;
        s.w_body_radps = w_rel + q0.inverse() * Vector3::new(0.0, 0.0, m.n);
        let tau = Vector3::new(5e-4, -3e-4, 8e-4);
        rows.clear();
        c.rows(0, &s, &m, &mut rows);
        let eps = 1e-3;
        let mut body = RigidBody::new(q0, s.w_body_radps, m.inertia_kgm2);
        body.step(&mut Wheels::default(), &tau, eps);
        let q1 = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -m.n * eps)
            * body.q_body_to_inertial;
        let w_rel1 = body.w_body_radps - q1.inverse() * Vector3::new(0.0, 0.0, m.n);
        for k in 0..3 {
            let fd = ((keep * keep - w_rel1[k] * w_rel1[k]) - rows[k].h) / eps;
            let model_rate = rows[k].lf + rows[k].lg.dot(&tau);
            assert!(
                (fd - model_rate).abs() < 1e-6,
                "axis {k}: {model_rate} vs {fd}"
            );
        }
    }
}
