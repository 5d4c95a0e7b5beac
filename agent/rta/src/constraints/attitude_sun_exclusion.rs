//! Constraint 10, attitude sun exclusion: the camera boresight (body +x)
//! stays at least θ_ko from the sun, so the sensor is never blinded.
//!
//! h = cos θ_ko − b·ŝ ≥ 0, relative degree 2 in torque: enforced as a
//! high-order CBF, ḧ + (k₁ + k₂)ḣ + k₁k₂h ≥ 0 (see [`crate::attitude`]).

use crate::attitude::{axis_terms, hocbf_row};
use crate::constraint::{Barrier, Channel, Hardness, Model, Param, Row, RtaState};
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub struct AttitudeSunExclusion {
    params: [Param; 4],
}

impl Default for AttitudeSunExclusion {
    fn default() -> Self {
        Self {
            params: [
                Param::new(
                    "k1",
                    "1/s",
                    0.05,
                    1e-4,
                    10.0,
                    "first high-order CBF gain (ψ = ḣ + k1·h)",
                ),
                Param::new(
                    "k2",
                    "1/s",
                    0.2,
                    1e-4,
                    10.0,
                    "second high-order CBF gain (ψ̇ + k2·ψ ≥ 0)",
                ),
                Param::new(
                    "angle_deg",
                    "deg",
                    20.0,
                    1.0,
                    90.0,
                    "smallest angle allowed between the boresight and the sun",
                ),
                Param::new(
                    "margin_deg",
                    "deg",
                    2.0,
                    0.0,
                    30.0,
                    "extra angle the barrier keeps (absorbs the 1 s hold of each torque)",
                ),
            ],
        }
    }
}

impl Barrier for AttitudeSunExclusion {
    fn name(&self) -> &'static str {
        "attitude_sun_exclusion"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Soft
    }
    fn channel(&self) -> Channel {
        Channel::Torque
    }
    fn help(&self) -> &'static str {
        "Keeps the camera boresight at least angle_deg away from the sun so the sensor is never blinded. The angle \
         responds to torque only through the body rate (relative degree 2), so the filter keeps the angle and its rate \
         of closure jointly in bounds (high-order barrier with gains k1, k2). Soft."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let (k1, k2, angle) = (
            self.params[0].value,
            self.params[1].value,
            self.params[2].value.to_radians(),
        );
        let keep = angle + self.params[3].value.to_radians();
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
    use crate::constraint::test_support::{model, state};
    use nalgebra::UnitQuaternion;

    #[test]
    fn h_and_phi_at_known_attitudes() {
        let m = model();
        let c = AttitudeSunExclusion::default();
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
