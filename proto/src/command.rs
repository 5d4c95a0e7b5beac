//! Operator commands, on the radio.
//!
//! * operator CLI → ground station: [`OperatorRequest`], a zenoh query on
//!   `ground/command`; the station answers with the deputy's
//!   [`CommandOutcome`] (or a timeout outcome of its own);
//! * ground station → deputy: [`Command`] on `deputy/<id>/command`, with a
//!   sequence number so a deputy can discard duplicates;
//! * deputy → ground station: [`CommandOutcome`] on `deputy/<id>/ack`.
//!
//! Later issues add authentication and access control.

use crate::wire::Message;
use crate::{ControllerKind, DeputyId};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum CommandBody {
    /// Switch the primary controller.
    SetController(ControllerKind),
    /// Turn an RTA constraint on or off (hard constraints refuse to turn off).
    RtaSetEnabled { constraint: String, enabled: bool },
    /// Set an RTA constraint parameter (validated against its range).
    RtaSetParam {
        constraint: String,
        param: String,
        value: f64,
    },
    /// Reorder the soft RTA constraints, highest priority (relaxed last) first.
    RtaSetPriority { order: Vec<String> },
    /// Change nothing; report the RTA configuration (constraints, enabled,
    /// priority, parameter values) in the outcome's `detail`.
    RtaShow,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Monotonic per ground station; a deputy ignores a seq it has already applied.
    pub seq: u64,
    pub body: CommandBody,
}

impl Message for Command {
    const KIND: u8 = 4;
    const NAME: &'static str = "Command";
}

/// Operator → ground station: please send `body` to `deputy` and tell me
/// what it said.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatorRequest {
    pub deputy: DeputyId,
    pub body: CommandBody,
    /// How long the station waits for the deputy's answer, ms.
    pub timeout_ms: u32,
}

impl Message for OperatorRequest {
    const KIND: u8 = 9;
    const NAME: &'static str = "OperatorRequest";
}

/// What became of a command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandOutcome {
    pub deputy: DeputyId,
    pub seq: u64,
    /// The deputy itself answered (false: the station's own outcome — no
    /// answer in time, could not send, or it stopped first).
    pub answered: bool,
    /// The deputy applied it.
    pub applied: bool,
    /// Why not, when not applied (refused by the deputy, or no answer).
    pub reason: Option<String>,
    /// Extra answer (JSON text), e.g. the RTA configuration for `RtaShow`.
    pub detail: Option<String>,
}

impl Message for CommandOutcome {
    const KIND: u8 = 10;
    const NAME: &'static str = "CommandOutcome";
}
