//! # halo flight software
//!
//! One deputy's flight software, independent of any transport: a sensor
//! message in, a filtered actuator command out, plus what it tells the
//! fleet and the ground. The deputy process (`halo-agent`) runs it over
//! zenoh, the in-process mission (`halo-mission`) runs it directly, and the
//! learning crate trains and evaluates its policies in it.
//!
//! | module | job |
//! |---|---|
//! | [`observation`] | validate a sensor message into typed, framed vectors |
//! | [`knowledge`] | what the deputy knows: coverage (own camera + fleet), peers' intents |
//! | [`guidance`] | viewpoint guidance: greedy or learned planner, CW or NNCS flyer |
//! | [`policy`] | policy inference: MLP forward pass, the NNCS and planner contracts, policy files |
//! | [`pointing`] | attitude control that points the camera at the chief |
//! | [`controller`] | the primary controllers: nncs, baseline, nmt, none, adversarial |
//! | [`software`] | the flight software: observation → controller → RTA → command |

pub mod controller;
pub mod guidance;
pub mod knowledge;
pub mod navigation;
pub mod observation;
pub mod overrides;
pub mod pointing;
pub mod policy;
pub mod safety;
pub mod software;

pub use controller::Controller;
pub use observation::Observation;
pub use software::FlightSoftware;
