//! Dynamics server → one deputy, on the plant bus: what the deputy's own
//! on-board sensors measure this tick. SI units; `_hill` vectors are in
//! Hill's frame (x radial, y along-track, z orbit normal) centred on the
//! chief; `_body` vectors are in the deputy's body frame.

use crate::keys::DeputyId;
use crate::wire::Message;
use serde::{Deserialize, Serialize};

/// A neighbour seen by the deputy's relative-navigation sensor (within the
/// configured sensor range). Does not need the radio.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeighborState {
    pub id: DeputyId,
    pub r_hill_m: [f64; 3],
    pub v_hill_mps: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensors {
    pub deputy: DeputyId,
    /// Tick this reading belongs to; the actuator command answering it must
    /// carry the same tick.
    pub tick: u64,
    /// Simulated time at the start of the tick.
    pub t_s: f64,
    /// Control step: the command is held for this long.
    pub dt_s: f64,
    /// Own position and velocity relative to the chief.
    pub r_hill_m: [f64; 3],
    pub v_hill_mps: [f64; 3],
    /// Own attitude, scalar first (w, x, y, z): rotates body vectors into Hill's frame.
    pub q_body_to_hill: [f64; 4],
    /// Own inertial angular velocity, in body axes (gyro).
    pub w_body_radps: [f64; 3],
    /// Reaction-wheel speeds (per body axis).
    pub wheel_speed_radps: [f64; 3],
    /// Chief attitude (w, x, y, z): rotates chief-body vectors into Hill's frame.
    pub q_chief_to_hill: [f64; 4],
    /// Chief inertial angular velocity in chief body axes.
    pub w_chief_body_radps: [f64; 3],
    /// Unit vector from the chief to the sun.
    pub sun_hill: [f64; 3],
    /// Indices of inspection points this deputy's camera saw for the first time during the last tick.
    pub new_points: Vec<u16>,
    /// Other deputies within sensor range.
    pub neighbors: Vec<NeighborState>,
    /// Δv spent so far, from the propulsion system's own accounting (‖u‖₁/m·dt summed).
    pub delta_v_used_mps: f64,
    /// Camera-face temperature, K.
    pub temperature_k: f64,
    /// Battery charge and capacity, J.
    pub battery_j: f64,
    pub battery_capacity_j: f64,
}

impl Message for Sensors {
    const KIND: u8 = 1;
    const NAME: &'static str = "Sensors";
}
