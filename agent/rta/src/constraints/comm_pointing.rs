//! Constraint 11, communication pointing: during scheduled contact windows
//! the antenna (body +y) stays within θ_c of the ground direction (nadir,
//! −x̂ in Hill's frame).
//!
//! h = a·ĝ − cos θ_c ≥ 0 inside a window (no row outside), relative degree
//! 2: high-order CBF as for the sun exclusion.

use crate::attitude::{axis_terms, hocbf_row};
use crate::constraint::{Barrier, Channel, Hardness, Model, Param, Row, RtaState};
use nalgebra::Vector3;

#[derive(Debug, Clone)]
pub struct CommPointing {
    params: [Param; 6],
}

impl Default for CommPointing {
    fn default() -> Self {
        Self {
            params: [
                Param::new("k1", "1/s", 0.05, 1e-4, 10.0, "first high-order CBF gain"),
                Param::new("k2", "1/s", 0.2, 1e-4, 10.0, "second high-order CBF gain"),
                Param::new("half_angle_deg", "deg", 30.0, 1.0, 90.0, "largest angle between the antenna and the ground direction during a window"),
                Param::new("first_window_s", "s", 2000.0, 0.0, 1e7, "start of the first contact window (mission time)"),
                Param::new("window_s", "s", 0.0, 0.0, 1e7, "length of each contact window (0: no windows, the default; the operator schedules them)"),
                Param::new("period_s", "s", 6118.0, 1.0, 1e7, "time between window starts"),
            ],
        }
    }
}

impl CommPointing {
    /// Is `t_s` inside a contact window?
    pub fn in_window(&self, t_s: f64) -> bool {
        let (start, len, period) = (
            self.params[3].value,
            self.params[4].value,
            self.params[5].value,
        );
        t_s >= start && len > 0.0 && (t_s - start).rem_euclid(period) < len
    }
}

impl Barrier for CommPointing {
    fn name(&self) -> &'static str {
        "comm_pointing"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Soft
    }
    fn channel(&self) -> Channel {
        Channel::Torque
    }
    fn help(&self) -> &'static str {
        "During each scheduled ground-contact window (first_window_s, then every period_s, for window_s) keeps the \
         antenna (body +y) within half_angle_deg of nadir. The camera may keep pointing at the chief: the filter uses \
         the free roll about the boresight first. Soft."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        if !self.in_window(s.t_s) {
            return;
        }
        let (k1, k2, angle) = (
            self.params[0].value,
            self.params[1].value,
            self.params[2].value.to_radians(),
        );
        let nadir = -Vector3::x();
        let terms = axis_terms(
            s,
            m,
            &Vector3::y(),
            &nadir,
            &Vector3::zeros(),
            angle.cos(),
            1.0,
        );
        let a = s.q_body_to_hill * Vector3::y();
        let phi = angle - a.dot(&nadir).clamp(-1.0, 1.0).acos();
        out.push(hocbf_row(index, terms, k1, k2, phi));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::test_support::{model, state};

    #[test]
    fn rows_only_inside_scheduled_windows() {
        let m = model();
        let mut c = CommPointing::default();
        let mut rows = Vec::new();
        c.rows(0, &state([50.0, 0.0, 0.0], [0.0; 3]), &m, &mut rows);
        assert!(rows.is_empty(), "no windows by default");
        c.set_param("window_s", 300.0).unwrap();
        assert!(
            !c.in_window(1999.0)
                && c.in_window(2000.0)
                && c.in_window(2299.0)
                && !c.in_window(2300.0)
        );
        assert!(c.in_window(2000.0 + 6118.0 + 10.0));
        let mut s = state([50.0, 0.0, 0.0], [0.0; 3]);
        s.t_s = 2100.0;
        // Antenna (body +y) turned onto nadir (−x): satisfied with margin.
        s.q_body_to_hill = nalgebra::UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            std::f64::consts::FRAC_PI_2,
        );
        c.rows(0, &s, &m, &mut rows);
        assert_eq!(rows.len(), 1);
        assert!((rows[0].h - (1.0 - 30f64.to_radians().cos())).abs() < 1e-12);
        assert!(c.set_param("half_angle_deg", 120.0).is_err());
    }
}
