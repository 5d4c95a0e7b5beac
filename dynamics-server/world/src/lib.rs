//! # halo world
//!
//! The shared world of a halo mission, without any transport: the
//! scenario every process runs with, the truth state of the chief and
//! every deputy advanced one tick at a time, what each deputy's sensors
//! measure, the events (joins, losses, collisions), and the lockstep rules
//! both the plant-bus server and the in-process mission follow.
//!
//! | module | what it holds |
//! |---|---|
//! | [`scenario`] | scenario files: defaults, validation, `--set` overrides |
//! | [`world`] | truth, sensors, actuator saturation, events, per-deputy reports |
//! | [`lockstep`] | the one copy of the lockstep rules: joins between ticks, end reasons |
//! | [`bench`] | in-process throughput of the world models |

pub mod bench;
pub mod journal;
pub mod lockstep;
pub mod scenario;
pub mod world;

pub use lockstep::Lockstep;
pub use scenario::Scenario;
pub use world::World;
