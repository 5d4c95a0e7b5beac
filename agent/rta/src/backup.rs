//! Verified backup controllers of the switching RTA.
//!
//! * [`braking`]: cancel the velocity relative to the chief (and the CWH
//!   drift acceleration), per-axis saturated. Used when the ASIF has no
//!   solution: it removes every closing speed.
//! * [`nmt_entry`]: drive the in-plane velocity to the closed
//!   natural-motion trajectory through the current position (ẋ = n·y/2,
//!   ẏ = −2n·x), after which the deputy coasts on a closed ellipse at no
//!   cost: the passively safe parking orbit the fuel limit latches onto.

use crate::attitude::PointingLaw;
use crate::barrier::AttitudeBackup;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

/// Torque of an attitude backup: the same pointing law the deputy flies,
/// aimed at ±sun (which turns at −n about ẑ).
pub fn attitude_backup_torque(b: AttitudeBackup, s: &RtaState, m: &Model) -> Vector3<f64> {
    let pd = PointingLaw {
        inertia_kgm2: m.inertia_kgm2,
        wheel_inertia_kgm2: 1.0,
        torque_max_nm: m.torque_max_nm,
        rate_max_radps: m.limits.body_rate_max_radps,
        pointing_gain_per_s: 0.1,
        rate_gain_per_s: 0.5,
        w_hill_radps: Vector3::new(0.0, 0.0, m.n),
    };
    let sun_rate = Vector3::new(0.0, 0.0, -m.n);
    let (axis, target) = match b {
        AttitudeBackup::AxisAwayFromSun(a) => (a, -s.sun_hill),
        AttitudeBackup::AxisToSun(a) => (a, s.sun_hill),
    };
    pd.point(
        &s.q_body_to_hill,
        &s.w_body_radps,
        &s.h_wheel_nms,
        &axis,
        &target,
        &sun_rate,
    )
}

/// Rate damping: the attitude fallback when the torque QP has no solution.
pub fn rate_damping(s: &RtaState, m: &Model) -> Vector3<f64> {
    let (w_rel, _) = crate::attitude::relative_rate(s, m);
    saturate(-m.inertia_kgm2.component_mul(&w_rel) * 0.5, m.torque_max_nm)
}

fn saturate(u: Vector3<f64>, u_max: f64) -> Vector3<f64> {
    u.map(|x| {
        if x.is_finite() {
            x.clamp(-u_max, u_max)
        } else {
            0.0
        }
    })
}

/// Thrust that brings the relative velocity to zero as fast as allowed.
pub fn braking(s: &RtaState, m: &Model) -> Vector3<f64> {
    let a_free = m.free_accel(&s.r_hill_m, &s.v_hill_mps);
    saturate(-(s.v_hill_mps / m.dt_s + a_free) * m.mass_kg, m.u_max_n)
}

/// Velocity of the closed natural-motion trajectory through `r`.
// No-drift condition ẏ₀ = −2n·x₀ and centred ellipse ẋ₀ = n·y₀/2 (Clohessy & Wiltshire 1960; reference §8).
pub fn nmt_velocity(r: &Vector3<f64>, v: &Vector3<f64>, n: f64) -> Vector3<f64> {
    Vector3::new(n * r[1] / 2.0, -2.0 * n * r[0], v[2])
}

/// Thrust toward the closed natural-motion trajectory through the current position.
pub fn nmt_entry(s: &RtaState, m: &Model) -> Vector3<f64> {
    let v_t = nmt_velocity(&s.r_hill_m, &s.v_hill_mps, m.n);
    saturate((v_t - s.v_hill_mps) * (m.mass_kg / m.dt_s), m.u_max_n)
}

/// Δv (‖·‖₁, m/s) needed to enter the closed trajectory from `s`.
pub fn nmt_entry_cost(s: &RtaState, m: &Model) -> f64 {
    (nmt_velocity(&s.r_hill_m, &s.v_hill_mps, m.n) - s.v_hill_mps)
        .abs()
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::barrier::test_support::{model, state};
    use halo_physics::cwh::{free_drift, state6, CwhStep};
    use proptest::prelude::*;

    fn fly(
        mut s: RtaState,
        m: &Model,
        steps: usize,
        ctl: fn(&RtaState, &Model) -> Vector3<f64>,
    ) -> RtaState {
        let step = CwhStep::new(m.n, m.dt_s, m.mass_kg);
        for _ in 0..steps {
            let u = ctl(&s, m);
            (s.r_hill_m, s.v_hill_mps) = step.step_rv(&s.r_hill_m, &s.v_hill_mps, &u);
        }
        s
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn braking_stops_the_deputy(p in prop::array::uniform3(-200.0f64..200.0), v in prop::array::uniform3(-1.0f64..1.0)) {
            let m = model();
            let s = fly(state(p, v), &m, 30, braking);
            prop_assert!(s.v_hill_mps.norm() < 1e-3, "{}", s.v_hill_mps);
        }

        #[test]
        fn nmt_entry_reaches_a_closed_trajectory(p in prop::array::uniform3(-200.0f64..200.0), v in prop::array::uniform3(-0.5f64..0.5)) {
            let m = model();
            let s = fly(state(p, v), &m, 30, nmt_entry);
            // No along-track drift: after one orbit of free flight it is back where it was.
            let x = state6(&s.r_hill_m, &s.v_hill_mps);
            let back = free_drift(m.n, &x, std::f64::consts::TAU / m.n);
            prop_assert!((back - x).fixed_rows::<3>(0).norm() < 1e-2, "drift {}", (back - x).fixed_rows::<3>(0).norm());
            prop_assert!(nmt_entry_cost(&s, &m) < 1e-3);
        }
    }
}
