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

/// What the sender's RTA is doing: a receiver gives a peer the shared
/// (cooperative) deputy–deputy condition only while the peer advertises an
/// enabled deputy barrier and can still brake (no fuel latch).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtaAdvert {
    /// Constraint set flown (`multi`, `inspection-1v1`, …).
    pub set: String,
    /// The sender's deputy_collision barrier is on.
    pub deputy_barrier: bool,
    /// The sender's fuel limit has latched its parking backup.
    pub fuel_latched: bool,
    /// The sender's last decision flew a fallback (backup or least violation).
    pub fallback: bool,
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
    /// The sender's RTA, or `None` when it flies without one (`rta.set = "off"`).
    pub rta: Option<RtaAdvert>,
}

impl Message for FleetMessage {
    const KIND: u8 = 5;
    const NAME: &'static str = "FleetMessage";
}
