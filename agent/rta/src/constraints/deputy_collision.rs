//! Constraint 2, deputy–deputy collision, one row per sensed neighbour. Hard.
//!
//! h = √(k·a_max·(‖Δp‖ − r)) + Δp̂·Δv, Δ = own − neighbour. k = 4 assumes
//! both deputies brake (the neighbour is known to cooperate); k = 2 assumes
//! only this one does — used when cooperation is not known, e.g. when the
//! radio link to that neighbour is lost. A cooperating pair splits the
//! barrier condition: each enforces half of the drift term and of α(h).

use super::{collision_params, signed_sqrt, unit};
use crate::constraint::{Barrier, Hardness, Model, Param, Row, RtaState};

#[derive(Debug, Clone)]
pub struct DeputyCollision {
    params: [Param; 6],
}

impl DeputyCollision {
    /// With a safety margin added to the radius the barrier keeps.
    pub fn with_margin(a_max: f64, margin_m: f64) -> Self {
        Self {
            params: collision_params(
                a_max,
                margin_m,
                "centre-to-centre collision distance between two deputies",
                "braking acceleration assumed available to each deputy",
            ),
        }
    }

    pub fn new(a_max: f64) -> Self {
        Self::with_margin(a_max, 0.0)
    }
}

impl Barrier for DeputyCollision {
    fn name(&self) -> &'static str {
        "deputy_collision"
    }
    fn hardness(&self) -> Hardness {
        Hardness::Hard
    }
    fn help(&self) -> &'static str {
        "Keeps radius_m between this deputy and every neighbour its relative-navigation sensor sees (no radio needed). \
         The barrier is the closing speed that braking can still cancel: with a cooperating neighbour both brake (4·a_max), \
         otherwise only this deputy does (2·a_max). Hard: never relaxed, cannot be disabled."
    }
    fn params(&self) -> &[Param] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [Param] {
        &mut self.params
    }
    fn rows(&self, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let (radius, a, margin) = (
            self.params[3].value,
            self.params[4].value,
            self.params[5].value,
        );
        let (alpha, bias) = crate::constraint::alpha_of(&self.params);
        for peer in &s.peers {
            let dp = s.r_hill_m - peer.r_hill_m;
            let dv = s.v_hill_mps - peer.v_hill_mps;
            let (ph, r) = unit(&dp);
            let k = if peer.cooperative { 4.0 } else { 2.0 };
            let (root, droot) = signed_sqrt(k * a, r - radius - margin);
            let pv = ph.dot(&dv);
            let h = root + pv + bias;
            let phi = r - radius;
            let dh_dp = ph * droot + (dv - ph * pv) / r;
            // Relative drift: the neighbour coasts (its own thrust is its RTA's business).
            let da = m.free_accel(&s.r_hill_m, &s.v_hill_mps)
                - m.free_accel(&peer.r_hill_m, &peer.v_hill_mps);
            // Decentralised responsibility (Wang, Ames & Egerstedt 2017, "Safety barrier
            // certificates for collisions-free multirobot systems"): a cooperating pair
            // shares ḣ ≥ −α(h), each deputy enforcing half of the drift and of α; an
            // uncooperative neighbour is assumed to coast and this deputy takes it all.
            let share = if peer.cooperative { 0.5 } else { 1.0 };
            out.push(Row {
                constraint: index,
                peer: Some(peer.id),
                h,
                phi,
                lf: share * (dh_dp.dot(&dv) + ph.dot(&da)),
                lg: ph / m.mass_kg,
                alpha: share * alpha.eval(h),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::test_support::*;
    use crate::constraint::Peer;
    use nalgebra::Vector3;

    fn with_peer(coop: bool) -> RtaState {
        let mut s = state([50.0, 20.0, -10.0], [0.1, -0.2, 0.0]);
        s.peers.push(Peer {
            id: 2,
            r_hill_m: Vector3::new(30.0, 25.0, -5.0),
            v_hill_mps: Vector3::new(-0.05, 0.1, 0.02),
            cooperative: coop,
        });
        s
    }

    #[test]
    fn factor_is_4_with_a_cooperating_peer_and_2_otherwise() {
        let m = model();
        let c = DeputyCollision::new(0.07812);
        let mut s = state([30.0, 0.0, 0.0], [0.0; 3]);
        s.peers.push(Peer {
            id: 2,
            r_hill_m: Vector3::zeros() + Vector3::new(0.0, 0.0, 0.0),
            v_hill_mps: Vector3::zeros(),
            cooperative: true,
        });
        let h4 = h_at(&c, &s, &m).unwrap();
        s.peers[0].cooperative = false;
        let h2 = h_at(&c, &s, &m).unwrap();
        assert!((h4 - (4.0f64 * 0.07812 * 20.0).sqrt()).abs() < 1e-12);
        assert!((h2 - (2.0f64 * 0.07812 * 20.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let m = model();
        let c = DeputyCollision::new(0.07812);
        check_gradient(&c, &with_peer(false), &m, 1e-5);
        // Cooperating: same gradient, half the drift and α in the row.
        let mut coop = Vec::new();
        c.rows(0, &with_peer(true), &m, &mut coop);
        let eps = 1e-6;
        let s0 = with_peer(true);
        let shift = |t: f64| {
            let mut x = s0.clone();
            x.r_hill_m += s0.v_hill_mps * t;
            x.v_hill_mps += m.free_accel(&s0.r_hill_m, &s0.v_hill_mps) * t;
            x.peers[0].r_hill_m += s0.peers[0].v_hill_mps * t;
            x.peers[0].v_hill_mps +=
                m.free_accel(&s0.peers[0].r_hill_m, &s0.peers[0].v_hill_mps) * t;
            x
        };
        let fd = (h_at(&c, &shift(eps), &m).unwrap() - h_at(&c, &shift(-eps), &m).unwrap())
            / (2.0 * eps);
        assert!(
            (2.0 * coop[0].lf - fd).abs() < 1e-5 * (1.0 + fd.abs()),
            "{} vs {fd}",
            2.0 * coop[0].lf
        );
    }

    #[test]
    fn no_neighbours_no_rows() {
        let mut rows = Vec::new();
        DeputyCollision::new(0.07812).rows(
            0,
            &state([50.0, 0.0, 0.0], [0.0; 3]),
            &model(),
            &mut rows,
        );
        assert!(rows.is_empty());
    }
}
