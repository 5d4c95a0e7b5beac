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

use crate::constraint::{gains, Param};
use nalgebra::Vector3;

/// Parameters shared by the collision barriers: α gains, radius, braking
/// authority and the margin kept beyond the radius.
pub(crate) fn collision_params(
    a_max: f64,
    margin_m: f64,
    radius_doc: &'static str,
    a_doc: &'static str,
) -> [Param; 6] {
    let [c1, c3, bias] = gains(0.01, 0.001, 0.0);
    [
        c1,
        c3,
        bias,
        Param::new("radius_m", "m", halo_physics::constants::COLLISION_DISTANCE_M, 1.0, 1000.0, radius_doc),
        Param::new("a_max_mps2", "m/s²", a_max, 1e-4, 1.0, a_doc),
        Param::new("margin_m", "m", margin_m, 0.0, 100.0, "extra distance the barrier keeps beyond radius_m (absorbs the 1 s hold of each command)"),
    ]
}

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
