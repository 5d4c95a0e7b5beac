//! # halo agent: the deputy process
//!
//! A deputy process connects to the **plant bus** (its own sensors and
//! actuators, served by the dynamics server) and, separately, to the
//! **radio network**: its ground link (a client of the ground station,
//! with store-and-forward telemetry) and its crosslinks (a zenoh peer of
//! its own, one connection per neighbour). It runs the flight software of
//! `halo-flight` between them ([`node`]). Each control tick it turns a
//! sensor reading into an actuator command; nothing on that path waits for
//! the radio. What it does when any of this is lost: [`behaviour`].

pub mod behaviour;
mod commands;
mod links;
pub mod node;
mod radio;

pub use commands::CommandEntry;
pub use node::{run, AgentError, AgentOptions, AgentRecord, AgentSummary};
pub use radio::{sender_matches_key, RecordsReport};
