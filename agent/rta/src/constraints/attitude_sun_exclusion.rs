//! Constraint 10, attitude sun exclusion: the camera boresight (body +x)
//! stays at least θ_ko from the sun, so the sensor is never blinded.
//!
//! h = cos θ_ko − b·ŝ ≥ 0, relative degree 2 in torque: enforced as a
//! high-order CBF, ḧ + (k₁ + k₂)ḣ + k₁k₂h ≥ 0 (see [`crate::attitude`]).

use crate::attitude::{axis_terms, hocbf_row};
use crate::barrier::{Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

static SPEC: Spec = Spec {
    name: "attitude_sun_exclusion",
    hardness: Hardness::Soft,
    channel: Channel::Torque,
    help: "Keeps the camera boresight at least angle_deg away from the sun so the sensor is never blinded. The angle \
         responds to torque only through the body rate (relative degree 2), so the filter keeps the angle and its rate \
         of closure jointly in bounds (high-order barrier with gains k1, k2). Soft.",
};

param_set! {
    /// Parameters of [`AttitudeSunExclusion`].
    pub struct SunExclusionParams {
        k1: "1/s" in [1e-4, 10.0] => "first high-order CBF gain (ψ = ḣ + k1·h)",
        k2: "1/s" in [1e-4, 10.0] => "second high-order CBF gain (ψ̇ + k2·ψ ≥ 0)",
        angle_deg: "deg" in [1.0, 90.0] => "smallest angle allowed between the boresight and the sun",
        margin_deg: "deg" in [0.0, 30.0] => "extra angle the barrier keeps (absorbs the 1 s hold of each torque)",
    }
}

#[derive(Debug, Clone, Copy)]
pub struct AttitudeSunExclusion;

impl AttitudeSunExclusion {
    pub fn new() -> Constraint<Self> {
        Constraint::new(
            Self,
            SunExclusionParams {
                k1: 0.05,
                k2: 0.2,
                angle_deg: 20.0,
                margin_deg: 2.0,
            },
        )
    }
}

impl Kernel for AttitudeSunExclusion {
    type Params = SunExclusionParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(
        &self,
        p: &SunExclusionParams,
        index: usize,
        s: &RtaState,
        m: &Model,
        out: &mut Vec<Row>,
    ) {
        let (k1, k2, angle) = (p.k1, p.k2, p.angle_deg.to_radians());
        let keep = angle + p.margin_deg.to_radians();
        let w_sun = Vector3::new(0.0, 0.0, -m.n);
        let terms = axis_terms(s, m, &Vector3::x(), &s.sun_hill, &w_sun, keep.cos(), -1.0);
        let b = s.q_body_to_hill * Vector3::x();
        let phi = b.dot(&s.sun_hill).clamp(-1.0, 1.0).acos() - angle;
        out.push(hocbf_row(index, terms, k1, k2, phi));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::{model, state};
    use crate::barrier::Barrier;
    use nalgebra::UnitQuaternion;

    #[test]
    fn h_and_phi_at_known_attitudes() {
        let m = model();
        let c = AttitudeSunExclusion::new();
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        s.sun_hill = Vector3::x();
        // Boresight 90° from the sun, at rest in Hill's frame.
        s.q_body_to_hill =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        s.w_body_radps = s.q_body_to_hill.inverse() * Vector3::new(0.0, 0.0, m.n);
        let mut rows = Vec::new();
        c.rows(0, &s, &m, &mut rows);
        let r = rows[0];
        assert!((r.h - 22f64.to_radians().cos()).abs() < 1e-12, "{}", r.h);
        assert!((r.phi - 70f64.to_radians()).abs() < 1e-12);
        // Boresight on the sun: violated.
        s.q_body_to_hill = UnitQuaternion::identity();
        rows.clear();
        c.rows(0, &s, &m, &mut rows);
        assert!(rows[0].h < 0.0 && rows[0].phi < 0.0);
    }
}
