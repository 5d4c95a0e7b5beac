//! One module per barrier constraint. Each states its h(x), its gradient
//! (hand-derived, or by forward-mode automatic differentiation where the
//! algebra is long), its parameters with units and ranges, and a help text.
//! Every gradient is tested against finite differences.

pub mod angular_velocity;
pub mod attitude_sun_exclusion;
pub mod battery;
pub mod chief_collision;
pub mod comm_pointing;
pub mod deputy_collision;
pub mod keep_in_zone;
pub mod passively_safe;
pub mod passively_safe_peer;
pub mod speed_limit;
pub mod sun_keep_out;
pub mod temperature;
pub mod velocity_limit;

use crate::param_set;
use nalgebra::Vector3;

param_set! {
    /// Parameters of the collision barriers ([`chief_collision`],
    /// [`deputy_collision`]): α gains, radius, braking authority and the
    /// margin kept beyond the radius.
    pub struct CollisionParams { @gains
        radius_m: "m" in [1.0, 1000.0] => "centre-to-centre collision distance (the two bodies' radii together)",
        a_max_mps2: "m/s²" in [1e-4, 1.0] => "braking acceleration assumed available to each deputy",
        margin_m: "m" in [0.0, 100.0] => "extra distance the barrier keeps beyond radius_m (absorbs the 1 s hold of each command)",
        smoothing_s: "s" in [0.0, 10.0] => "sample time the braking root is smoothed for at the boundary, so that a deputy held there does not chatter (0: the raw root, as the reference filter)",
    }
}

impl CollisionParams {
    /// The reference gains (c1 = 0.01, c3 = 0.001, no bias), the raw root.
    pub fn new(radius_m: f64, a_max_mps2: f64, margin_m: f64) -> Self {
        Self {
            c1: 0.01,
            c3: 0.001,
            bias: 0.0,
            radius_m,
            a_max_mps2,
            margin_m,
            smoothing_s: 0.0,
        }
    }

    /// The same, the root smoothed for the sample time `dt_s` ([`signed_sqrt`]).
    pub fn smoothed(self, dt_s: f64) -> Self {
        Self {
            smoothing_s: dt_s.clamp(0.0, 10.0),
            ..self
        }
    }
}

/// σ multiple by which the hard collision barriers are tightened for the
/// estimate's uncertainty: the distance margin grows by K·σ_r and the
/// closing speed is taken K·σ_v worse (K = 3: one-sided 99.87 % per check
/// for Gaussian estimate errors within the navigation filter's covariance).
pub const K_SIGMA: f64 = 3.0;

/// √(2a·d) with the sign of d, and its derivative w.r.t. d. Used by the
/// braking-distance barriers: positive outside the keep-out boundary,
/// negative inside, continuous across it.
///
/// With a sample time `smoothing_s` = dt > 0 the root is smoothed at the
/// boundary to g(d) = √(2a(|d| + ε)) − √(2aε), ε = a·dt²/2, with d's sign
/// (0: the raw √, as the reference filter). The raw √ has an infinite
/// slope at d = 0: a deputy held on the boundary (a primary pushing in) is
/// driven there in finite time, and sampled every dt the filtered command
/// alternates in sign at growing amplitude. Linearised about the boundary,
/// h = g'(0)·d + v held at ḣ = −α·h has the eigenvalues 1 − g'(0)·dt and
/// 1 − α·dt; ε = a·dt²/2 puts g'(0) = 1/dt, the first at 0 (dead-beat)
/// instead of below −1. g ≤ √(2a|d|) (√ is subadditive), so the barrier
/// only tightens, by at most √(2aε) = a·dt of closing speed, and the
/// braking it asks for, g·g' ≤ a, stays within a.
// Braking-distance CBF, Dunlap et al. 2023 ("Run time assured reinforcement learning for safe spacecraft inspection"); the smoothing's eigenvalues from the linearised sampled loop (Ogata, "Discrete-time control systems", 2nd ed., §4-2: stable inside the unit circle).
#[inline]
pub(crate) fn signed_sqrt(two_a: f64, d: f64, smoothing_s: f64) -> (f64, f64) {
    if smoothing_s <= 0.0 {
        let dd = d.abs().max(1e-9);
        let root = (two_a * dd).sqrt();
        let value = if d >= 0.0 { root } else { -root };
        // d/dd of ±√(2a|d|) = a/√(2a|d|) on both sides.
        return (value, 0.5 * two_a / root);
    }
    let eps = 0.25 * two_a * smoothing_s * smoothing_s;
    let root = (two_a * (d.abs() + eps)).sqrt().max(1e-12);
    let magnitude = root - (two_a * eps).sqrt();
    let value = if d >= 0.0 { magnitude } else { -magnitude };
    // d/dd of ±g(|d|) = a/√(2a(|d| + ε)) on both sides.
    (value, 0.5 * two_a / root)
}

/// Unit vector and norm, guarded at the origin.
#[inline]
pub(crate) fn unit(p: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let r = p.norm().max(1e-9);
    (p / r, r)
}

#[cfg(test)]
mod tests {
    use super::signed_sqrt;
    use proptest::prelude::*;

    proptest! {
        // The smoothing's claims, checked for any braking authority, sample
        // time and distance: below the raw √ by at most a·dt, a slope of
        // 1/dt at the boundary (never more), the braking it asks for within
        // a, odd in d, and the derivative its finite difference.
        #[test]
        fn the_smoothed_braking_root_is_conservative_and_has_a_bounded_slope(
            a in 1e-4f64..1.0, dt in 0.05f64..5.0, d in -500.0f64..500.0,
        ) {
            let (g, dg) = signed_sqrt(2.0 * a, d, dt);
            let raw = (2.0 * a * d.abs()).sqrt();
            prop_assert!(g.abs() <= raw + 1e-12);
            prop_assert!(g.abs() >= raw - a * dt - 1e-12);
            prop_assert!(g * d >= 0.0);
            prop_assert!((signed_sqrt(2.0 * a, -d, dt).0 + g).abs() < 1e-12);
            prop_assert!(dg * dt <= 1.0 + 1e-12);
            prop_assert!(g.abs() * dg <= a * (1.0 + 1e-12));
            let h = 1e-6 * (1.0 + d.abs());
            if d.abs() > 2.0 * h {
                let fd = (signed_sqrt(2.0 * a, d + h, dt).0 - signed_sqrt(2.0 * a, d - h, dt).0) / (2.0 * h);
                prop_assert!((fd - dg).abs() <= 1e-5 * (1.0 + dg), "{fd} vs {dg}");
            }
        }
    }

    #[test]
    fn at_the_boundary_the_slope_is_one_over_the_sample_time() {
        for dt in [0.1, 1.0, 2.0] {
            let (g, dg) = signed_sqrt(2.0 * 0.07812, 0.0, dt);
            assert_eq!(g, 0.0);
            assert!((dg * dt - 1.0).abs() < 1e-12, "{dg}");
        }
    }
}
