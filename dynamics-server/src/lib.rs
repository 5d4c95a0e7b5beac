//! # halo dynamics server
//!
//! The shared world of a halo mission. It owns simulated time and the truth
//! state of the chief and every deputy, and talks to each deputy only over
//! the plant bus (its sensors and actuators).
//!
//! | module | what it models |
//! |---|---|
//! | [`cwh`] | Clohessy–Wiltshire relative translation, exact discrete STM |
//! | [`orbit`] | two-body + J2 in ECI, Hill-frame resolution |
//! | [`attitude`] | quaternion kinematics, Euler's equations, reaction wheels |
//! | [`chief`] | the chief's tumble modes |
//! | [`sun`] | sun direction |
//! | [`inspection`] | inspection points and the camera test |
//! | [`world`] | everything together, one tick at a time, plus sensors |
//! | [`scenario`] | scenario files |
//! | [`server`] | the zenoh process: clocks, joins and leaves |
//! | [`bench`] | in-process throughput benchmark |

pub mod attitude;
pub mod bench;
pub mod chief;
pub mod constants;
pub mod cwh;
pub mod inspection;
pub mod orbit;
pub mod scenario;
pub mod server;
pub mod sun;
pub mod thermal_power;
pub mod world;

pub use scenario::Scenario;
pub use world::World;
