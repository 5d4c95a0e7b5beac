//! # halo ground station
//!
//! The ground station is the **radio network's router**, a telemetry sink
//! and the operator's way to the deputies:
//!
//! * [`station`]: hears every deputy's numbered records (telemetry, RTA
//!   events; each kept once, acknowledged in its heartbeat so a deputy
//!   sends again what was lost), heartbeats and radio liveliness (the
//!   health of each ground link); appends records to `telemetry.jsonl` /
//!   `rta.jsonl`; forwards
//!   operator commands (`ground/command` queries) to deputies with a
//!   sequence number and answers with each deputy's outcome; writes a
//!   per-deputy digest and the command log to `ground.json` when it stops.
//! * [`state`]: what the station knows of the fleet, and the typed views
//!   of it the operator asks for (status, RTA timeline, command history);
//! * [`operator`]: the client side of a command (`halo ground rta`) and of
//!   a question (`halo ground status`, `timeline`, `history`);
//! * [`views`]: what the operator sees, rendered from typed reports (the
//!   command line's tables and JSON; a web interface can share them).
//!
//! Authentication and access control come in a later release.

pub mod operator;
pub mod state;
pub mod station;
pub mod views;
