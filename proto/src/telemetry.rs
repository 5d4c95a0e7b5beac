//! Deputy → ground, on the radio: what the deputy reports about itself.

use crate::keys::DeputyId;
use crate::wire::Message;
use crate::ControllerKind;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    pub deputy: DeputyId,
    pub tick: u64,
    pub t_s: f64,
    /// Own estimated state (from on-board sensors).
    pub r_hill_m: [f64; 3],
    pub v_hill_mps: [f64; 3],
    pub delta_v_used_mps: f64,
    /// Points this deputy's own camera has seen.
    pub points_seen_own: u32,
    /// Fraction of points known seen by the fleet (own camera plus peers' reports).
    pub coverage_known: f64,
    /// Primary controller in use.
    pub controller: ControllerKind,
    /// Viewpoint the guidance is flying to, if any.
    pub target_viewpoint: Option<u16>,
    /// Fleet messages that arrived too late to be applied at their scheduled tick.
    pub late_fleet_messages: u64,
    /// Malformed messages dropped so far (all links).
    pub malformed_messages: u64,
}

impl Message for Telemetry {
    const KIND: u8 = 3;
    const NAME: &'static str = "Telemetry";
}
