//! # halo ground station
//!
//! In this release the ground station is the **radio network's router**
//! and a telemetry sink: it hears every deputy's telemetry and radio
//! liveliness, appends each message to `telemetry.jsonl`, and writes a
//! per-deputy digest to `ground.json` when it stops. Operator commands
//! (with acknowledgements and access control) come in a later release; the
//! wire type already exists in `halo_proto::command`.

pub mod station;
