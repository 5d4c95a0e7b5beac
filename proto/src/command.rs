//! Ground → deputy, on the radio: operator commands. Later issues add
//! acknowledgements and access control; the sequence number is already
//! here so a deputy can discard duplicates.

use crate::wire::Message;
use crate::ControllerKind;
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
