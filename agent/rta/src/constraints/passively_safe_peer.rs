//! Passively safe to peers (the reference's multi-agent variant of
//! constraint 5): if this deputy's thrusters failed now and every
//! neighbour coasted too, no pair would come within the radius over the
//! horizon. One row per sensed neighbour. Soft.
//!
//! CWH is linear, so the pair's relative drift is the drift of the
//! relative state: h = min_{k=1..N} ‖Φ_rr(kΔt)Δp + Φ_rv(kΔt)Δv‖ − r with
//! Δ = own − neighbour, and ∇h w.r.t. the own state is (Φ_rrᵀû_k, Φ_rvᵀû_k)
//! at the minimising k. In ḣ the neighbour is assumed to coast: its
//! thrust is its own RTA's business.

use super::passively_safe::{DriftParams, FreeDrift};
use crate::barrier::{Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::params::Gains;
use crate::state::{Model, RtaState};

static SPEC: Spec = Spec {
    name: "passively_safe_peer",
    hardness: Hardness::Soft,
    channel: Channel::Thrust,
    help: "If this deputy's thrusters failed right now and every neighbour coasted too, no pair would come within radius_m \
         over the next horizon_steps × step_s seconds. One row per neighbour the relative-navigation sensor sees; the \
         closed-form CWH drift of the pair's relative state is checked at each sample. Soft.",
};

#[derive(Debug, Clone)]
pub struct PassivelySafePeer {
    drift: FreeDrift,
}

impl PassivelySafePeer {
    /// Keep every pair's free drift `radius_m` apart (mean motion `n`).
    pub fn new(n: f64, radius_m: f64) -> Constraint<Self> {
        Constraint::new(
            Self {
                drift: FreeDrift::new(n),
            },
            DriftParams::new(radius_m),
        )
    }
}

impl Kernel for PassivelySafePeer {
    type Params = DriftParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rebuild(&mut self, p: &DriftParams) {
        self.drift.rebuild(p);
    }
    fn rows(&self, p: &DriftParams, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let (alpha, bias) = p.gains();
        for peer in &s.peers {
            let dp = s.r_hill_m - peer.r_hill_m;
            let dv = s.v_hill_mps - peer.v_hill_mps;
            let (d, dh_dp, dh_dv) = self.drift.closest(&dp, &dv);
            let radius = p.radius_m;
            let h = d - radius + bias;
            let da = m.free_accel(&s.r_hill_m, &s.v_hill_mps)
                - m.free_accel(&peer.r_hill_m, &peer.v_hill_mps);
            out.push(Row {
                constraint: index,
                peer: Some(peer.id),
                h,
                phi: d - radius,
                lf: dh_dp.dot(&dv) + dh_dv.dot(&da),
                lg: dh_dv / m.mass_kg,
                alpha: alpha.eval(h),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::*;
    use crate::barrier::Barrier;
    use crate::state::Peer;
    use halo_physics::cwh::free_drift;
    use nalgebra::{Vector3, Vector6};

    fn with_peer(p: [f64; 3], v: [f64; 3]) -> RtaState {
        let mut s = state([60.0, -20.0, 10.0], [-0.3, 0.1, 0.05]);
        s.peers.push(Peer {
            id: 4,
            r_hill_m: Vector3::from(p),
            v_hill_mps: Vector3::from(v),
            cooperative: true,
            sigma_r_m: 0.0,
            sigma_v_mps: 0.0,
        });
        s
    }

    #[test]
    fn h_is_the_closest_approach_of_both_drifts() {
        let m = model();
        let c = PassivelySafePeer::new(m.n, 10.0);
        let s = with_peer([20.0, -25.0, 5.0], [0.2, 0.1625, 0.1125]);
        let h = h_at(&c, &s, &m).unwrap();
        // Brute force: drift both spacecraft separately and compare.
        let own = Vector6::new(60.0, -20.0, 10.0, -0.3, 0.1, 0.05);
        let other = Vector6::new(20.0, -25.0, 5.0, 0.2, 0.1625, 0.1125);
        let brute = (1..=100)
            .map(|k| {
                let t = k as f64;
                (free_drift(m.n, &own, t) - free_drift(m.n, &other, t))
                    .fixed_rows::<3>(0)
                    .norm()
            })
            .fold(f64::INFINITY, f64::min);
        assert!((h - (brute - 10.0)).abs() < 1e-9, "{h} vs {}", brute - 10.0);
        // Closing head-on from 41 m apart: they would pass through each other.
        assert!(h < 0.0);
        // No neighbour, no row.
        let mut rows = Vec::new();
        c.rows(0, &state([60.0, 0.0, 0.0], [0.0; 3]), &m, &mut rows);
        assert!(rows.is_empty());
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let m = model();
        let mut c = PassivelySafePeer::new(m.n, 10.0);
        let s = with_peer([10.0, 30.0, -5.0], [0.05, -0.1, 0.0]);
        check_gradient(&c, &s, &m, 1e-5);
        c.set_param("horizon_steps", 300.0).unwrap();
        check_gradient(&c, &s, &m, 1e-5);
        assert!(c.set_param("radius_m", 0.0).is_err());
        assert_eq!(c.p.radius_m, 10.0);
    }
}
