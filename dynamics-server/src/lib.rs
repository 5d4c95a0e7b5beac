//! # halo dynamics server
//!
//! The plant-bus process of a halo mission: a zenoh router for the plant
//! bus (each deputy's own sensors and actuators), the world from
//! `halo-world`, and the clock that paces it ([`server`]). The physics and
//! the lockstep rules are the compute crates' (`halo-physics`,
//! `halo-world`); this crate owns only the process.

pub mod server;

pub use server::{run, LatencyStats, ServerError, Timing, WorldReport};
