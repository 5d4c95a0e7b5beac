//! One deputy → dynamics server, on the plant bus: the actuator command
//! answering one sensor tick. The server saturates it per axis.

use crate::keys::DeputyId;
use crate::wire::Message;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorCommand {
    pub deputy: DeputyId,
    /// The sensor tick this command answers.
    pub tick: u64,
    /// Thrust force in Hill's axes, N (held for the tick: zero-order hold).
    pub thrust_hill_n: [f64; 3],
    /// Reaction-wheel torque applied to the body, body axes, N·m.
    pub torque_body_nm: [f64; 3],
}

impl Message for ActuatorCommand {
    const KIND: u8 = 2;
    const NAME: &'static str = "ActuatorCommand";
}
