//! Deputy ↔ deputy, on the radio: shared intent and coverage. A deputy must
//! work alone when these stop arriving.

use crate::keys::DeputyId;
use crate::wire::Message;
use serde::{Deserialize, Serialize};

/// Where a deputy is going next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Intent {
    pub viewpoint: u16,
    pub r_target_hill_m: [f64; 3],
    pub arrival_t_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetMessage {
    pub from: DeputyId,
    /// Sensor tick at which the sender produced this message. Receivers
    /// apply it a fixed number of ticks later, so lockstep runs stay
    /// deterministic despite radio timing.
    pub tick: u64,
    pub intent: Option<Intent>,
    /// Every inspection point the sender knows has been seen.
    pub seen_points: Vec<u16>,
}

impl Message for FleetMessage {
    const KIND: u8 = 5;
    const NAME: &'static str = "FleetMessage";
}
