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

use crate::constraint::{reference_a_max, Barrier, Model};
use crate::constraints::{
    angular_velocity::AngularVelocity, attitude_sun_exclusion::AttitudeSunExclusion,
    battery::Battery, chief_collision::ChiefCollision, comm_pointing::CommPointing,
    deputy_collision::DeputyCollision, keep_in_zone::KeepInZone, passively_safe::PassivelySafe,
    passively_safe_peer::PassivelySafePeer, speed_limit::SpeedLimit, sun_keep_out::SunKeepOut,
    temperature::Temperature, velocity_limit::VelocityLimit,
};
use halo_physics::constants::{BODY_RATE_MAX_RADPS, COLLISION_DISTANCE_M, CRASH_RADIUS_M};

pub const SET_NAMES: [&str; 4] = ["inspection-1v1", "multi", "docking", "off"];

/// r_max and v_max of the reference a_max.
const R_MAX_M: f64 = 1000.0;
const V_MAX_MPS: f64 = 1.0;
/// Margin the `multi` set's collision barriers keep beyond the 10 m collision distance.
const MARGIN_M: f64 = 0.5;
/// The `multi` set's chief barrier: the 15 m inspection crash radius
/// (reference §4) + `MARGIN_M`, over the 10 m contact distance.
const CRASH_MARGIN_M: f64 = CRASH_RADIUS_M - COLLISION_DISTANCE_M + MARGIN_M;

/// The barriers of set `name`, in default priority order (first = rank 1,
/// relaxed last), and whether the fuel limit applies.
pub fn build(name: &str, m: &Model) -> Option<(Vec<Box<dyn Barrier>>, bool)> {
    let a = reference_a_max(m, R_MAX_M, V_MAX_MPS);
    let reference = || -> Vec<Box<dyn Barrier>> {
        vec![
            Box::new(ChiefCollision::new(a)),
            Box::new(PassivelySafe::new(m.n)),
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
            v[0] = Box::new(ChiefCollision::with_margin(a, CRASH_MARGIN_M));
            v.insert(1, Box::new(DeputyCollision::with_margin(a, MARGIN_M)));
            v.insert(3, Box::new(PassivelySafePeer::new(m.n)));
            v.push(Box::new(AngularVelocity::new(BODY_RATE_MAX_RADPS)));
            v.push(Box::new(AttitudeSunExclusion::default()));
            v.push(Box::new(Temperature::default()));
            v.push(Box::new(Battery::default()));
            v.push(Box::new(CommPointing::default()));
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
