//! # halo agent: the deputy process
//!
//! A deputy process connects to the **plant bus** (its own sensors and
//! actuators, served by the dynamics server) and, separately, to the
//! **radio network** (ground and other deputies), and runs the flight
//! software of `halo-flight` between them ([`node`]). Each control tick it
//! turns a sensor reading into an actuator command; nothing on that path
//! waits for the radio.

mod links;
pub mod node;
mod radio;

pub use node::{run, AgentError, AgentOptions, AgentRecord, AgentSummary};
pub use radio::{sender_matches_key, RecordsReport};
