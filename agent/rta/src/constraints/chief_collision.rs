//! Constraint 1, chief collision (safe separation): keep ‖p‖ ≥ r with
//! enough braking distance. Hard: never relaxed.
//!
//! h = √(2·a_max·(‖p‖ − r)) + p̂·v   (inside r: −√(2·a_max·(r − ‖p‖)) + p̂·v)
//! ∇ₚh = a_max/√(2a_max|‖p‖−r|)·p̂ + (v − (p̂·v)p̂)/‖p‖,  ∇ᵥh = p̂.
//!
//! With an uncertain estimate (σ_r, σ_v per axis) r grows by K·σ_r and h
//! drops by K·σ_v ([`super::K_SIGMA`]): safe for the estimate ⇒ safe for
//! the truth while the error stays within K σ.

use super::{signed_sqrt, unit, CollisionParams, K_SIGMA};
use crate::barrier::{row, Channel, Constraint, Hardness, Kernel, Row, Spec};
use crate::params::Gains;
use crate::state::{Model, RtaState};

/// The constraint's name (its rows are waived for a parked deputy whose
/// coast is verified clear of the chief).
pub const NAME: &str = "chief_collision";

static SPEC: Spec = Spec {
    name: NAME,
    hardness: Hardness::Hard,
    channel: Channel::Thrust,
    help: "Keeps the deputy outside radius_m of the chief's centre. The barrier is the speed toward the chief the deputy \
         could still cancel by braking at a_max_mps2 before reaching radius_m; the filter removes just enough of the \
         commanded thrust to keep it non-negative. Hard: never relaxed, cannot be disabled.",
};

#[derive(Debug, Clone, Copy)]
pub struct ChiefCollision;

impl ChiefCollision {
    /// Keep `radius_m` (+ `margin_m`) from the chief's centre, assuming
    /// braking at `a_max`.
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

impl Kernel for ChiefCollision {
    type Params = CollisionParams;
    fn spec(&self) -> &'static Spec {
        &SPEC
    }
    fn rows(
        &self,
        prm: &CollisionParams,
        index: usize,
        s: &RtaState,
        m: &Model,
        out: &mut Vec<Row>,
    ) {
        let (radius, margin) = (prm.radius_m, prm.margin_m);
        let (p, v) = (&s.r_hill_m, &s.v_hill_mps);
        let (ph, r) = unit(p);
        // Braking a closing speed accelerates along +p̂: what is left there.
        let a = m.braking_accel(prm.a_max_mps2, &ph);
        // Estimate uncertainty: K·σ more distance kept, K·σ worse closing speed.
        let margin = margin + K_SIGMA * s.sigma_r_m;
        let (root, droot) = signed_sqrt(2.0 * a, r - radius - margin, prm.smoothing_s);
        let pv = ph.dot(v);
        let h = root + pv - K_SIGMA * s.sigma_v_mps;
        let dh_dp = ph * droot + (v - ph * pv) / r;
        out.push(row(
            index,
            (h, r - radius),
            (&dh_dp, &ph),
            s,
            m,
            prm.gains(),
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::*;

    #[test]
    fn h_at_known_states() {
        let m = model();
        let c = ChiefCollision::new(10.0, 0.07812);
        // At rest 60 m out: √(2·0.07812·50).
        let h = h_at(&c, &state([60.0, 0.0, 0.0], [0.0; 3]), &m).unwrap();
        assert!((h - (2.0f64 * 0.07812 * 50.0).sqrt()).abs() < 1e-12);
        // Closing at exactly the braking speed: h = 0.
        let vb = (2.0f64 * 0.07812 * 50.0).sqrt();
        assert!(
            h_at(&c, &state([0.0, 60.0, 0.0], [0.0, -vb, 0.0]), &m)
                .unwrap()
                .abs()
                < 1e-12
        );
        // Inside the sphere: negative.
        assert!(h_at(&c, &state([5.0, 0.0, 0.0], [0.0; 3]), &m).unwrap() < 0.0);
    }

    #[test]
    fn smoothed_for_the_step_h_is_the_smoothed_root() {
        // At rest 60 m out, dt = 1 s: √(2a·50 + a²) − a (ε = a/2,
        // `signed_sqrt`), within a·dt below the raw √(2a·50).
        let m = model();
        let a = 0.07812f64;
        let c = ChiefCollision::smoothed(10.0, a, 0.0, 1.0);
        let h = h_at(&c, &state([60.0, 0.0, 0.0], [0.0; 3]), &m).unwrap();
        let raw = (2.0 * a * 50.0).sqrt();
        assert!((h - ((2.0 * a * 50.0 + a * a).sqrt() - a)).abs() < 1e-12);
        assert!(h < raw && h > raw - a);
        // On the boundary, at rest: h = 0.
        let h0 = h_at(&c, &state([0.0, 10.0, 0.0], [0.0; 3]), &m).unwrap();
        assert!(h0.abs() < 1e-12, "{h0}");
        for (p, v) in [
            ([60.0, 10.0, -5.0], [0.1, -0.3, 0.05]),
            ([10.05, 0.0, 0.5], [-0.01, 0.0, 0.0]),
        ] {
            check_gradient(&c, &state(p, v), &m, 1e-5);
        }
    }

    #[test]
    fn the_estimate_uncertainty_tightens_the_barrier() {
        let m = model();
        let c = ChiefCollision::new(10.0, 0.07812);
        let exact = state([60.0, 0.0, 0.0], [-0.1, 0.0, 0.0]);
        let h0 = h_at(&c, &exact, &m).unwrap();
        let noisy = exact.clone().with_uncertainty(1.0, 0.02);
        let h1 = h_at(&c, &noisy, &m).unwrap();
        // √(2a(50 − 3·1)) − 0.1 − 3·0.02.
        let want = (2.0f64 * 0.07812 * 47.0).sqrt() - 0.1 - 0.06;
        assert!((h1 - want).abs() < 1e-12, "{h1} vs {want}");
        assert!(h1 < h0);
        // The gradient is unchanged by constant margins.
        check_gradient(&c, &noisy, &m, 1e-5);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let m = model();
        let c = ChiefCollision::new(10.0, 0.07812);
        for (p, v) in [
            ([60.0, 10.0, -5.0], [0.1, -0.3, 0.05]),
            ([12.0, -3.0, 4.0], [-0.2, 0.1, 0.0]),
            ([6.0, 1.0, 0.0], [0.0, 0.2, 0.0]),
        ] {
            check_gradient(&c, &state(p, v), &m, 1e-5);
        }
    }
}
