//! Constraint 14, angular-velocity limits: |ω_rel,k| ≤ ω_max on each body
//! axis (2°/s), ω_rel the body rate relative to Hill's frame.
//!
//! h_k = ω_max² − ω_rel,k²; ḣ_k = −2ω_rel,k·(J⁻¹τ + drift)_k: relative
//! degree 1 in torque, one row per axis.

use crate::attitude::relative_rate;
use crate::barrier::{Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::params::Gains;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

static SPEC: Spec = Spec {
    name: "angular_velocity",
    hardness: Hardness::Soft,
    channel: Channel::Torque,
    help: "Keeps the body rate about each body axis (relative to Hill's frame) within ±w_max_radps, against aggressive \
         slews. Enforced on the reaction-wheel torque. Soft.",
};

param_set! {
    /// Parameters of [`AngularVelocity`].
    pub struct AngularVelocityParams { @gains
        w_max_radps: "rad/s" in [1e-4, 1.0] => "largest body rate about each body axis, relative to Hill's frame",
        margin: "fraction" in [0.0, 0.5] => "the barrier keeps this fraction below w_max_radps (absorbs the 1 s hold of each torque)",
    }
}

#[derive(Debug, Clone, Copy)]
pub struct AngularVelocity;

impl AngularVelocity {
    pub fn new(w_max: f64) -> Constraint<Self> {
        Constraint::new(
            Self,
            AngularVelocityParams {
                c1: 0.5,
                c3: 0.0,
                bias: 0.0,
                w_max_radps: w_max,
                margin: 0.1,
            },
        )
    }
}

impl Kernel for AngularVelocity {
    type Params = AngularVelocityParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(
        &self,
        p: &AngularVelocityParams,
        index: usize,
        s: &RtaState,
        m: &Model,
        out: &mut Vec<Row>,
    ) {
        let w_max = p.w_max_radps;
        let w_keep = w_max * (1.0 - p.margin);
        let (alpha, bias) = p.gains();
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
    use crate::barrier::test_support::{model, state};
    use crate::barrier::Barrier;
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
