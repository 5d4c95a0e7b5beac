//! The low-level neural-network control system (NNCS) contract: what the
//! network sees and what its outputs mean. The flight software flies it
//! ([`crate::guidance`]); the `waypoint` task in the learning crate trains
//! it. A policy file whose spec differs from this is refused.
//!
//! **Observation** ([`nncs_obs`], [`NNCS_OBS_LEN`] values), all in Hill's
//! frame: the offset to the waypoint r_wp − r (/100 m), the velocity
//! (/0.3 m/s), the velocity correction a CW two-impulse transfer would
//! need now to arrive on time, Δv_req = Φ_rv⁻¹(r_wp − Φ_rr r) − v
//! (/0.1 m/s, clamped to ±5, zero in the last [`COAST_S`] s where the
//! inverse blows up), the time to go (/1200 s), the distance to the
//! waypoint (/100 m) and the position (/100 m). Δv_req is a feature, not
//! a command: the policy decides when and how to fire.
//!
//! **Action**: 5 thrust levels per axis ([`LEVELS`]: −1, −0.1, 0, 0.1,
//! 1 × u_max), one categorical head per axis (multi-discrete, index
//! 25·ix + 5·iy + iz), held for the 1 s control step. The reference's 3
//! levels (±u_max, 0) cannot trim a transfer: one 1 s pulse is
//! 0.083 m/s, and even the ideal quantised CW law chatters (4.6 m/s
//! instead of 0.9 m/s over 3 hops), so two fine levels were added.

use halo_physics::cwh::transfer_velocity;
use nalgebra::Vector3;

pub const NNCS_OBS_LEN: usize = 14;
/// Thrust levels per axis, × u_max.
pub const LEVELS: [f64; 5] = [-1.0, -0.1, 0.0, 0.1, 1.0];
/// Per-axis categorical heads of the NNCS action.
pub const NNCS_HEADS: [usize; 3] = [LEVELS.len(); 3];
/// Number of joint actions.
pub const NNCS_ACTIONS: usize = LEVELS.len().pow(3);
/// The joint action that thrusts on no axis.
pub const NNCS_COAST: usize = (LEVELS.len() / 2) * (LEVELS.len() * LEVELS.len() + LEVELS.len() + 1);
/// The NNCS runs at this control step, s.
pub const NNCS_STEP_S: f64 = 1.0;
/// No transfer correction is asked for in the last this-many seconds.
pub const COAST_S: f64 = 30.0;
/// Hop durations the planner may command, s (none near kπ/n = 3059 s).
pub const HOP_TIMES_S: [f64; 3] = [300.0, 600.0, 1200.0];

/// The CW transfer correction owed now, m/s (zero while coasting in).
pub fn required_dv(
    n: f64,
    r_hill_m: &Vector3<f64>,
    v_hill_mps: &Vector3<f64>,
    r_wp_hill_m: &Vector3<f64>,
    t_go_s: f64,
) -> Vector3<f64> {
    if t_go_s <= COAST_S {
        return Vector3::zeros();
    }
    transfer_dv(n, r_hill_m, v_hill_mps, r_wp_hill_m, t_go_s)
}

/// The CW transfer correction owed now, even while coasting in, m/s.
// CW targeting: v0 = Φ_rv⁻¹ (r1 − Φ_rr r0) (Vallado §6.8); Δv_req = v0 − v.
pub fn transfer_dv(
    n: f64,
    r_hill_m: &Vector3<f64>,
    v_hill_mps: &Vector3<f64>,
    r_wp_hill_m: &Vector3<f64>,
    t_go_s: f64,
) -> Vector3<f64> {
    transfer_velocity(n, r_hill_m, r_wp_hill_m, t_go_s)
        .map(|v0| v0 - v_hill_mps)
        .unwrap_or_else(Vector3::zeros)
}

/// Half-angle the planner keeps viewpoints away from the anti-sun
/// direction: the RTA's 30° sun keep-out cone plus a 10° margin.
pub const SUN_CONE_MARGIN_DEG: f64 = 40.0;

/// Is `r_hill_m` inside the sun keep-out cone (with margin)? The cone's
/// axis is −ŝ: from there the camera, looking at the chief, faces the sun.
pub fn in_sun_cone(r_hill_m: &Vector3<f64>, sun_hill: &Vector3<f64>) -> bool {
    r_hill_m.norm() > 0.0 && r_hill_m.angle(&-sun_hill) < SUN_CONE_MARGIN_DEG.to_radians()
}

/// The NNCS observation (see the module documentation).
pub fn nncs_obs(
    n: f64,
    r_hill_m: &Vector3<f64>,
    v_hill_mps: &Vector3<f64>,
    r_wp_hill_m: &Vector3<f64>,
    t_go_s: f64,
) -> [f64; NNCS_OBS_LEN] {
    let e = r_wp_hill_m - r_hill_m;
    let dv = required_dv(n, r_hill_m, v_hill_mps, r_wp_hill_m, t_go_s);
    let c = |x: f64| (x / 0.1).clamp(-5.0, 5.0);
    [
        e.x / 100.0,
        e.y / 100.0,
        e.z / 100.0,
        v_hill_mps.x / 0.3,
        v_hill_mps.y / 0.3,
        v_hill_mps.z / 0.3,
        c(dv.x),
        c(dv.y),
        c(dv.z),
        (t_go_s / 1200.0).clamp(0.0, 2.0),
        e.norm() / 100.0,
        r_hill_m.x / 100.0,
        r_hill_m.y / 100.0,
        r_hill_m.z / 100.0,
    ]
}

/// Thrust of a multi-discrete NNCS action index, N (Hill's axes).
pub fn nncs_thrust(action: usize, u_max_n: f64) -> Vector3<f64> {
    let l = LEVELS.len();
    let level = |i: usize| LEVELS[i % l] * u_max_n;
    Vector3::new(level(action / (l * l)), level(action / l), level(action))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::actions::split_action;
    use halo_physics::constants::MEAN_MOTION_RADPS;
    use halo_physics::cwh::State6;

    #[test]
    fn thrust_levels_match_the_per_axis_heads() {
        let mut parts = [0; 3];
        for a in 0..NNCS_ACTIONS {
            split_action(a, &NNCS_HEADS, &mut parts);
            let u = nncs_thrust(a, 2.0);
            for k in 0..3 {
                assert_eq!(u[k], 2.0 * LEVELS[parts[k]]);
            }
        }
        assert_eq!(nncs_thrust(NNCS_COAST, 1.0), Vector3::zeros());
        assert_eq!(nncs_thrust(NNCS_ACTIONS - 1, 1.0), Vector3::repeat(1.0));
    }

    #[test]
    fn required_dv_is_zero_on_a_cw_transfer_and_while_coasting() {
        let n = MEAN_MOTION_RADPS;
        let r0 = Vector3::new(60.0, 0.0, 0.0);
        let r1 = Vector3::new(0.0, 60.0, 20.0);
        let v0 = transfer_velocity(n, &r0, &r1, 600.0).unwrap();
        // On the transfer: nothing owed, now and 300 s later (free drift).
        assert!(required_dv(n, &r0, &v0, &r1, 600.0).norm() < 1e-9);
        let x = halo_physics::cwh::free_drift(
            n,
            &State6::new(r0.x, r0.y, r0.z, v0.x, v0.y, v0.z),
            300.0,
        );
        let (r, v) = (
            x.fixed_rows::<3>(0).into_owned(),
            x.fixed_rows::<3>(3).into_owned(),
        );
        assert!(required_dv(n, &r, &v, &r1, 300.0).norm() < 1e-6);
        // At rest: the whole first burn is owed.
        assert!((required_dv(n, &r0, &Vector3::zeros(), &r1, 600.0) - v0).norm() < 1e-12);
        assert_eq!(
            required_dv(n, &r0, &Vector3::zeros(), &r1, COAST_S),
            Vector3::zeros()
        );
    }
}
