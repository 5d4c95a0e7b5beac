//! Named constraint sets.
//!
//! * `inspection-1v1`: exactly the reference `Inspection1v1RTA`
//!   (run-time-assurance 1.18): the same 8 barriers (chief_collision,
//!   speed_limit, keep_in_zone, sun_keep_out, passively_safe, velocity_x/y/z),
//!   constants, α gains and biases, a_max = u_max/m − 3n²·r_max − 2n·v_max
//!   = 0.07812 m/s², and the 6 thrust box rows ±1 N.
//! * `multi` (default): `inspection-1v1` plus one deputy_collision row and
//!   one passively_safe_peer row per sensed neighbour, the fuel limit as a switching constraint, and the
//!   torque-channel constraints angular_velocity, attitude_sun_exclusion,
//!   temperature, battery and comm_pointing. Its deputy_collision barrier
//!   keeps a 0.5 m margin over the 10 m collision distance (the filter's
//!   one-step guard predicts a neighbour as coasting; the margin covers
//!   the neighbour's own thrust). Its chief_collision barrier keeps the
//!   inspection task's 15 m crash radius plus that 0.5 m (margin 5.5 m
//!   over the 10 m contact distance; operators may lower `margin_m`).
//! * `docking`: the reference docking constraints, speed_limit (slower
//!   closer in, v0 + v1·‖p‖) and velocity_x/y/z, without the chief
//!   collision and keep-out barriers that would forbid docking.
//! * `off`: no filtering (for comparisons only).

use crate::barrier::Barrier;
use crate::constraints::{
    angular_velocity::AngularVelocity, attitude_sun_exclusion::AttitudeSunExclusion,
    battery::Battery, chief_collision::ChiefCollision, comm_pointing::CommPointing,
    deputy_collision::DeputyCollision, keep_in_zone::KeepInZone, passively_safe::PassivelySafe,
    passively_safe_peer::PassivelySafePeer, speed_limit::SpeedLimit, sun_keep_out::SunKeepOut,
    temperature::Temperature, velocity_limit::VelocityLimit,
};
use crate::state::Model;

pub const SET_NAMES: [&str; 4] = ["inspection-1v1", "multi", "docking", "off"];

/// Every constraint any set can hold, in the `multi` set's order.
pub const CONSTRAINT_NAMES: [&str; 15] = [
    "chief_collision",
    "deputy_collision",
    "passively_safe",
    "passively_safe_peer",
    "keep_in_zone",
    "speed_limit",
    "velocity_x",
    "velocity_y",
    "velocity_z",
    "sun_keep_out",
    "angular_velocity",
    "attitude_sun_exclusion",
    "temperature",
    "battery",
    "comm_pointing",
];

/// r_max and v_max of the reference a_max.
const R_MAX_M: f64 = 1000.0;
const V_MAX_MPS: f64 = 1.0;
/// Margin the `multi` set's collision barriers keep beyond the collision distance.
const MARGIN_M: f64 = 0.5;

/// The barriers of set `name`, in default priority order (first = rank 1,
/// relaxed last), and whether the fuel limit applies. Radii and the body
/// rate limit come from the model's envelope ([`crate::state::Limits`]).
pub fn build(name: &str, m: &Model) -> Option<(Vec<Box<dyn Barrier>>, bool)> {
    let a = m.reference_a_max(R_MAX_M, V_MAX_MPS);
    let l = m.limits;
    let reference = || -> Vec<Box<dyn Barrier>> {
        vec![
            Box::new(ChiefCollision::new(l.chief_collision_m, a)),
            Box::new(PassivelySafe::new(m.n, l.chief_collision_m)),
            Box::new(KeepInZone::new(a)),
            Box::new(SpeedLimit::new(m.n)),
            Box::new(VelocityLimit::new(0)),
            Box::new(VelocityLimit::new(1)),
            Box::new(VelocityLimit::new(2)),
            Box::new(SunKeepOut::new(a)),
        ]
    };
    match name {
        "inspection-1v1" => Some((reference(), false)),
        "multi" => {
            let mut v = reference();
            // The chief barrier keeps the inspection crash radius (reference
            // §4) plus the margin, over the contact distance.
            // The braking barriers' roots are smoothed for the filter's step
            // (`signed_sqrt`): held on a boundary, the raw root chatters.
            let crash_margin_m = l.keep_out_m - l.chief_collision_m + MARGIN_M;
            v[0] = Box::new(ChiefCollision::smoothed(
                l.chief_collision_m,
                a,
                crash_margin_m,
                m.dt_s,
            ));
            v[2] = Box::new(KeepInZone::smoothed(a, m.dt_s));
            v.insert(
                1,
                Box::new(DeputyCollision::smoothed(
                    l.deputy_collision_m,
                    a,
                    MARGIN_M,
                    m.dt_s,
                )),
            );
            v.insert(
                3,
                Box::new(PassivelySafePeer::new(m.n, l.deputy_collision_m)),
            );
            v.push(Box::new(AngularVelocity::new(l.body_rate_max_radps)));
            v.push(Box::new(AttitudeSunExclusion::new()));
            v.push(Box::new(Temperature::new()));
            v.push(Box::new(Battery::new()));
            v.push(Box::new(CommPointing::new()));
            Some((v, true))
        }
        "docking" => Some((
            vec![
                Box::new(SpeedLimit::new(m.n)),
                Box::new(VelocityLimit::new(0)),
                Box::new(VelocityLimit::new(1)),
                Box::new(VelocityLimit::new(2)),
            ],
            false,
        )),
        "off" => Some((Vec::new(), false)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_constraint_of_every_set_is_listed_once() {
        let m = Model::reference(1.0);
        let mut seen = std::collections::BTreeSet::new();
        for set in SET_NAMES {
            let (barriers, _) = build(set, &m).unwrap();
            for b in barriers {
                assert!(
                    CONSTRAINT_NAMES.contains(&b.spec().name),
                    "{}",
                    b.spec().name
                );
                seen.insert(b.spec().name);
            }
        }
        assert_eq!(seen.len(), CONSTRAINT_NAMES.len());
    }

    #[test]
    fn the_multi_set_takes_its_radii_and_rate_limit_from_the_envelope() {
        let mut m = Model::reference(1.0);
        let p = |m: &Model, c: &str, k: &str| {
            let (b, _) = build("multi", m).unwrap();
            let b = b.into_iter().find(|b| b.spec().name == c).unwrap();
            b.params().into_iter().find(|p| p.name == k).unwrap().value
        };
        assert_eq!(p(&m, "chief_collision", "margin_m"), 5.5);
        m.limits.chief_collision_m = 12.0;
        m.limits.keep_out_m = 20.0;
        m.limits.deputy_collision_m = 8.0;
        m.limits.body_rate_max_radps = 0.01;
        assert_eq!(p(&m, "chief_collision", "radius_m"), 12.0);
        assert_eq!(p(&m, "chief_collision", "margin_m"), 8.5);
        assert_eq!(p(&m, "passively_safe", "radius_m"), 12.0);
        assert_eq!(p(&m, "deputy_collision", "radius_m"), 8.0);
        assert_eq!(p(&m, "passively_safe_peer", "radius_m"), 8.0);
        assert_eq!(p(&m, "angular_velocity", "w_max_radps"), 0.01);
    }
}
