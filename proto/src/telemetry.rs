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
    /// RTA steps that changed the command so far.
    pub rta_interventions: u64,
    /// Constraints binding at the last intervention.
    pub rta_last_binding: Vec<String>,
    /// The deputy's view of each of its radio links.
    pub links: Vec<crate::health::LinkView>,
    /// On the RTA's passively safe parking orbit (its fuel latch, or the
    /// ground lost for long).
    pub parked: bool,
    /// What flies: the policy set's name (a learned policy), or the
    /// controller's (`baseline`, `nmt`, …).
    pub policy: String,
    /// The operator's override in force, if any.
    pub overriding: Option<crate::OverrideCommand>,
}

impl Message for Telemetry {
    const KIND: u8 = 3;
    const NAME: &'static str = "Telemetry";
}

/// One constraint in an RTA event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BindingConstraint {
    pub name: String,
    /// Barrier value h at the decision.
    pub h: f64,
    pub slack: f64,
}

/// The RTA started intervening, or intervened for a different reason, or
/// stopped: the operator's timeline ("RTA intervened at t = 1234 s because
/// of chief_collision").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RtaEvent {
    pub deputy: DeputyId,
    pub tick: u64,
    pub t_s: f64,
    /// false: the filter stopped intervening at this tick.
    pub intervened: bool,
    pub binding: Vec<BindingConstraint>,
    pub u_des_n: [f64; 3],
    pub u_act_n: [f64; 3],
    pub fallback: Option<String>,
    pub solve_time_us: f64,
}

impl Message for RtaEvent {
    const KIND: u8 = 8;
    const NAME: &'static str = "RtaEvent";
}
