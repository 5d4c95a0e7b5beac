//! Constraint 11, communication pointing: during scheduled contact windows
//! the antenna (body +y) stays within θ_c of the ground direction (nadir,
//! −x̂ in Hill's frame).
//!
//! h = a·ĝ − cos θ_c ≥ 0 inside a window (no row outside), relative degree
//! 2: high-order CBF as for the sun exclusion.

use crate::attitude::{axis_terms, hocbf_row};
use crate::barrier::{Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

static SPEC: Spec = Spec {
    name: "comm_pointing",
    hardness: Hardness::Soft,
    channel: Channel::Torque,
    help: "During each scheduled ground-contact window (first_window_s, then every period_s, for window_s) keeps the \
         antenna (body +y) within half_angle_deg of nadir. The camera may keep pointing at the chief: the filter uses \
         the free roll about the boresight first. Soft.",
};

param_set! {
    /// Parameters of [`CommPointing`].
    pub struct CommPointingParams {
        k1: "1/s" in [1e-4, 10.0] => "first high-order CBF gain",
        k2: "1/s" in [1e-4, 10.0] => "second high-order CBF gain",
        half_angle_deg: "deg" in [1.0, 90.0] => "largest angle between the antenna and the ground direction during a window",
        first_window_s: "s" in [0.0, 1e7] => "start of the first contact window (mission time)",
        window_s: "s" in [0.0, 1e7] => "length of each contact window (0: no windows, the default; the operator schedules them)",
        period_s: "s" in [1.0, 1e7] => "time between window starts",
    }
}

impl CommPointingParams {
    /// Is `t_s` inside a contact window?
    pub fn in_window(&self, t_s: f64) -> bool {
        let (start, len, period) = (self.first_window_s, self.window_s, self.period_s);
        t_s >= start && len > 0.0 && (t_s - start).rem_euclid(period) < len
    }
}

#[derive(Debug, Clone, Copy)]
pub struct CommPointing;

impl CommPointing {
    pub fn new() -> Constraint<Self> {
        Constraint::new(
            Self,
            CommPointingParams {
                k1: 0.05,
                k2: 0.2,
                half_angle_deg: 30.0,
                first_window_s: 2000.0,
                window_s: 0.0,
                period_s: 6118.0,
            },
        )
    }
}

impl Kernel for CommPointing {
    type Params = CommPointingParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(
        &self,
        p: &CommPointingParams,
        index: usize,
        s: &RtaState,
        m: &Model,
        out: &mut Vec<Row>,
    ) {
        if !p.in_window(s.t_s) {
            return;
        }
        let (k1, k2, angle) = (p.k1, p.k2, p.half_angle_deg.to_radians());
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
    use crate::barrier::test_support::{model, state};
    use crate::barrier::Barrier;

    #[test]
    fn rows_only_inside_scheduled_windows() {
        let m = model();
        let mut c = CommPointing::new();
        let mut rows = Vec::new();
        c.rows(0, &state([50.0, 0.0, 0.0], [0.0; 3]), &m, &mut rows);
        assert!(rows.is_empty(), "no windows by default");
        c.set_param("window_s", 300.0).unwrap();
        assert!(
            !c.p.in_window(1999.0)
                && c.p.in_window(2000.0)
                && c.p.in_window(2299.0)
                && !c.p.in_window(2300.0)
        );
        assert!(c.p.in_window(2000.0 + 6118.0 + 10.0));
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
