//! # halo agent: one deputy's flight software
//!
//! A deputy process connects to the **plant bus** (its own sensors and
//! actuators, served by the dynamics server) and, separately, to the
//! **radio network** (ground and other deputies). Each control tick it
//! turns a sensor reading into an actuator command; nothing on that path
//! waits for the radio.
//!
//! | module | job |
//! |---|---|
//! | [`observation`] | validate a sensor message into typed, framed vectors |
//! | [`knowledge`] | what the deputy knows: coverage (own camera + fleet), peers' intents |
//! | [`guidance`] | viewpoint guidance: greedy or learned planner, CW or NNCS flyer |
//! | [`learn`] | learned autonomy: environments, PPO, DQN, policy files, training, evaluation |
//! | [`pointing`] | attitude control that points the camera at the chief |
//! | [`controller`] | the primary controllers: nncs, baseline, nmt, none, adversarial |
//! | [`node`] | the process: plant loop, radio task, telemetry |

pub mod controller;
pub mod flight;
pub mod guidance;
pub mod inprocess;
pub mod knowledge;
pub mod learn;
pub mod node;
pub mod observation;
pub mod pointing;
pub mod rta;

pub use controller::Controller;
pub use observation::Observation;
