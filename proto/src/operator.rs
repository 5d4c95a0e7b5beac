//! Operator ↔ ground station, on the radio: the operator's request to send
//! a command to one deputy, a zenoh query on `ground/command`; the station
//! answers with the deputy's [`CommandOutcome`] (or its own
//! [`crate::command::Outcome::NoAnswer`]). This hop is where the
//! operator's identity and authorisation will live.

use crate::command::CommandBody;
#[cfg(doc)]
use crate::command::CommandOutcome;
use crate::wire::Message;
use crate::DeputyId;
use serde::{Deserialize, Serialize};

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
