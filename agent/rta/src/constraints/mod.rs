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
    }
}

impl CollisionParams {
    /// The reference gains (c1 = 0.01, c3 = 0.001, no bias).
    pub fn new(radius_m: f64, a_max_mps2: f64, margin_m: f64) -> Self {
        Self {
            c1: 0.01,
            c3: 0.001,
            bias: 0.0,
            radius_m,
            a_max_mps2,
            margin_m,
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
// Braking-distance CBF, Dunlap et al. 2023 ("Run time assured reinforcement learning for safe spacecraft inspection").
#[inline]
pub(crate) fn signed_sqrt(two_a: f64, d: f64) -> (f64, f64) {
    let dd = d.abs().max(1e-9);
    let root = (two_a * dd).sqrt();
    let value = if d >= 0.0 { root } else { -root };
    // d/dd of ±√(2a|d|) = a/√(2a|d|) on both sides.
    (value, 0.5 * two_a / root)
}

/// Unit vector and norm, guarded at the origin.
#[inline]
pub(crate) fn unit(p: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let r = p.norm().max(1e-9);
    (p / r, r)
}
