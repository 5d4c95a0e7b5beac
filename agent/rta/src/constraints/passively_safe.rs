//! Constraint 5, passively safe maneuver: if the thrusters failed now, the
//! free drift would stay clear of the chief over the horizon.
//!
//! h = min_{k=1..N} ‖p_free(k·Δt)‖ − r, with p_free(t) = Φ_rr(t)p + Φ_rv(t)v
//! the closed-form CWH drift; ∇h at the minimising k is
//! (Φ_rrᵀû_k, Φ_rvᵀû_k), û_k the unit drifted position. The Φ blocks are
//! tabulated once per (n, horizon).

use crate::barrier::{row, Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::param_set;
use crate::params::Gains;
use crate::state::{Model, RtaState};
use halo_physics::cwh::phi;
use nalgebra::{Matrix3, Vector3};

static SPEC: Spec = Spec {
    name: "passively_safe",
    hardness: Hardness::Soft,
    channel: Channel::Thrust,
    help: "If every thruster failed right now, the deputy's natural drift would stay radius_m from the chief for the next \
         horizon_steps × step_s seconds. The filter checks the closed-form CWH drift at each sample and keeps the closest \
         approach outside the radius. Soft.",
};

param_set! {
    /// Parameters of [`PassivelySafe`] and
    /// [`super::passively_safe_peer::PassivelySafePeer`].
    pub struct DriftParams { @gains
        radius_m: "m" in [1.0, 1000.0] => "distance the free drift must keep (from the chief's centre, or between the pair's centres)",
        horizon_steps: "steps" in [1.0, 10_000.0] => "number of drift samples checked",
        step_s: "s" in [0.1, 600.0] => "time between drift samples",
    }
}

impl DriftParams {
    /// The reference gains and horizon (100 samples, 1 s apart) at `radius_m`.
    pub fn new(radius_m: f64) -> Self {
        Self {
            c1: 0.01,
            c3: 0.001,
            bias: 0.0,
            radius_m,
            horizon_steps: 100.0,
            step_s: 1.0,
        }
    }
}

/// The closed-form free drift over the horizon: Φ_rr, Φ_rv at each sample.
#[derive(Debug, Clone)]
pub(crate) struct FreeDrift {
    n: f64,
    table: Vec<(Matrix3<f64>, Matrix3<f64>)>,
}

impl FreeDrift {
    pub(crate) fn new(n: f64) -> Self {
        Self {
            n,
            table: Vec::new(),
        }
    }

    pub(crate) fn rebuild(&mut self, p: &DriftParams) {
        let steps = p.horizon_steps.round() as usize;
        let dt = p.step_s;
        self.table = (1..=steps)
            .map(|k| {
                let p = phi(self.n, k as f64 * dt);
                (
                    p.fixed_view::<3, 3>(0, 0).into_owned(),
                    p.fixed_view::<3, 3>(0, 3).into_owned(),
                )
            })
            .collect();
    }

    pub(crate) fn closest(
        &self,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> (f64, Vector3<f64>, Vector3<f64>) {
        let mut best = (f64::INFINITY, 0usize, Vector3::zeros());
        for (k, (rr, rv)) in self.table.iter().enumerate() {
            let q = rr * p + rv * v;
            let d = q.norm();
            if d < best.0 {
                best = (d, k, q);
            }
        }
        let (d, k, q) = best;
        let Some((rr, rv)) = self.table.get(k) else {
            return (p.norm(), Vector3::zeros(), Vector3::zeros());
        };
        let u = q / d.max(1e-9);
        (d, rr.transpose() * u, rv.transpose() * u)
    }
}

#[derive(Debug, Clone)]
pub struct PassivelySafe {
    drift: FreeDrift,
}

impl PassivelySafe {
    /// Keep the free drift `radius_m` from the chief's centre (mean motion `n`).
    pub fn new(n: f64, radius_m: f64) -> Constraint<Self> {
        Constraint::new(
            Self {
                drift: FreeDrift::new(n),
            },
            DriftParams::new(radius_m),
        )
    }
}

impl Kernel for PassivelySafe {
    type Params = DriftParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rebuild(&mut self, p: &DriftParams) {
        self.drift.rebuild(p);
    }
    fn rows(&self, p: &DriftParams, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let (d, dh_dp, dh_dv) = self.drift.closest(&s.r_hill_m, &s.v_hill_mps);
        let h = d - p.radius_m;
        out.push(row(index, (h, h), (&dh_dp, &dh_dv), s, m, p.gains()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::*;
    use crate::barrier::Barrier;
    use halo_physics::cwh::free_drift;
    use nalgebra::Vector6;

    #[test]
    fn h_is_the_closest_free_drift_approach() {
        let m = model();
        let c = PassivelySafe::new(m.n, 10.0);
        // Heading straight at the chief at 0.5 m/s from 40 m: it would pass through.
        let s = state([40.0, 0.0, 0.0], [-0.5, 0.0, 0.0]);
        let h = h_at(&c, &s, &m).unwrap();
        let x0 = Vector6::new(40.0, 0.0, 0.0, -0.5, 0.0, 0.0);
        let brute = (1..=100)
            .map(|k| free_drift(m.n, &x0, k as f64).fixed_rows::<3>(0).norm())
            .fold(f64::INFINITY, f64::min);
        assert!((h - (brute - 10.0)).abs() < 1e-9);
        assert!(h < 0.0);
        // A closed natural-motion ellipse of 50 m is passively safe.
        let ellipse = state([0.0, 50.0, 0.0], [50.0 * m.n / 2.0, 0.0, 0.0]);
        assert!(h_at(&c, &ellipse, &m).unwrap() > 30.0);
    }

    #[test]
    fn gradient_matches_finite_differences_and_params_rebuild() {
        let m = model();
        let mut c = PassivelySafe::new(m.n, 10.0);
        check_gradient(&c, &state([60.0, -20.0, 10.0], [-0.3, 0.1, 0.05]), &m, 1e-5);
        c.set_param("horizon_steps", 300.0).unwrap();
        check_gradient(&c, &state([60.0, -20.0, 10.0], [-0.3, 0.1, 0.05]), &m, 1e-5);
        assert!(c.set_param("step_s", -1.0).is_err());
        assert_eq!(c.p.step_s, 1.0);
    }
}
