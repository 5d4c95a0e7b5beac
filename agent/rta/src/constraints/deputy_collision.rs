//! Constraint 2, deputy–deputy collision, one row per sensed neighbour. Hard.
//!
//! h = √(k·a_max·(‖Δp‖ − r)) + Δp̂·Δv, Δ = own − neighbour. k = 4 assumes
//! both deputies brake (the neighbour is known to cooperate); k = 2 assumes
//! only this one does — used when cooperation is not known, e.g. when the
//! radio link to that neighbour is lost. A cooperating pair splits the
//! barrier condition: each enforces half of the drift term and of α(h).

use super::{signed_sqrt, unit, CollisionParams, K_SIGMA};
use crate::barrier::{Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::params::Gains;
use crate::state::{Model, RtaState};

static SPEC: Spec = Spec {
    name: "deputy_collision",
    hardness: Hardness::Hard,
    channel: Channel::Thrust,
    help: "Keeps radius_m between this deputy and every neighbour its relative-navigation sensor sees (no radio needed). \
         The barrier is the closing speed that braking can still cancel: with a cooperating neighbour both brake (4·a_max), \
         otherwise only this deputy does (2·a_max). Hard: never relaxed, cannot be disabled.",
};

#[derive(Debug, Clone, Copy)]
pub struct DeputyCollision;

impl DeputyCollision {
    /// Keep `radius_m` (+ `margin_m`) from every sensed neighbour, assuming
    /// braking at `a_max` each.
    pub fn with_margin(radius_m: f64, a_max: f64, margin_m: f64) -> Constraint<Self> {
        Constraint::new(Self, CollisionParams::new(radius_m, a_max, margin_m))
    }

    /// The same, the braking root smoothed for the sample time `dt_s`.
    pub fn smoothed(radius_m: f64, a_max: f64, margin_m: f64, dt_s: f64) -> Constraint<Self> {
        Constraint::new(
            Self,
            CollisionParams::new(radius_m, a_max, margin_m).smoothed(dt_s),
        )
    }

    pub fn new(radius_m: f64, a_max: f64) -> Constraint<Self> {
        Self::with_margin(radius_m, a_max, 0.0)
    }
}

impl Kernel for DeputyCollision {
    type Params = CollisionParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(&self, p: &CollisionParams, index: usize, s: &RtaState, m: &Model, out: &mut Vec<Row>) {
        let (radius, a, margin) = (p.radius_m, p.a_max_mps2, p.margin_m);
        let (alpha, bias) = p.gains();
        for peer in &s.peers {
            let dp = s.r_hill_m - peer.r_hill_m;
            let dv = s.v_hill_mps - peer.v_hill_mps;
            let (ph, r) = unit(&dp);
            // Relative braking: this deputy's authority left along +Δp̂, plus a
            // cooperating neighbour's (assumed whole); v² = 2·A·d, so k·a = 2·A
            // (k = 4 cooperating, 2 not, with every thruster).
            let own = m.braking_accel(a, &ph);
            let k_a = 2.0 * (own + if peer.cooperative { a } else { 0.0 });
            // Both estimates' uncertainty (independent errors add in quadrature).
            let sr = s.sigma_r_m.hypot(peer.sigma_r_m);
            let sv = s.sigma_v_mps.hypot(peer.sigma_v_mps);
            let (root, droot) = signed_sqrt(k_a, r - radius - margin - K_SIGMA * sr, p.smoothing_s);
            let pv = ph.dot(&dv);
            let h = root + pv + bias - K_SIGMA * sv;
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
    use crate::barrier::test_support::*;
    use crate::barrier::Barrier;
    use crate::state::Peer;
    use nalgebra::Vector3;

    fn with_peer(coop: bool) -> RtaState {
        let mut s = state([50.0, 20.0, -10.0], [0.1, -0.2, 0.0]);
        s.peers.push(Peer {
            id: 2,
            r_hill_m: Vector3::new(30.0, 25.0, -5.0),
            v_hill_mps: Vector3::new(-0.05, 0.1, 0.02),
            cooperative: coop,
            sigma_r_m: 0.0,
            sigma_v_mps: 0.0,
        });
        s
    }

    #[test]
    fn factor_is_4_with_a_cooperating_peer_and_2_otherwise() {
        let m = model();
        let c = DeputyCollision::new(10.0, 0.07812);
        let mut s = state([30.0, 0.0, 0.0], [0.0; 3]);
        s.peers.push(Peer {
            id: 2,
            r_hill_m: Vector3::zeros() + Vector3::new(0.0, 0.0, 0.0),
            v_hill_mps: Vector3::zeros(),
            cooperative: true,
            sigma_r_m: 0.0,
            sigma_v_mps: 0.0,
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
        let c = DeputyCollision::new(10.0, 0.07812);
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
        DeputyCollision::new(10.0, 0.07812).rows(
            0,
            &state([50.0, 0.0, 0.0], [0.0; 3]),
            &model(),
            &mut rows,
        );
        assert!(rows.is_empty());
    }
}
