//! # halo physics
//!
//! The models of a halo mission, as pure functions and small state types:
//! SI units, frames in the names (`r_hill_m`, `q_body_to_hill`), every
//! formula citing its source and tested against a closed form or finite
//! differences. No I/O, no transport: the world, the RTA's prediction model,
//! the training environments and the guidance all compute with these.
//!
//! | module | what it models |
//! |---|---|
//! | [`constants`] | the reference constants (orbit, deputy, chief, inspection, safety) |
//! | [`docking`] | the docking task: the port, the speed limit, how an approach ends |
//! | [`cwh`] | Clohessy–Wiltshire relative translation, exact discrete STM, CW targeting |
//! | [`orbit`] | two-body + J2 in ECI, Hill-frame resolution |
//! | [`attitude`] | quaternion kinematics, Euler's equations, reaction wheels |
//! | [`chief`] | the chief's tumble modes |
//! | [`sun`] | sun direction |
//! | [`inspection`] | inspection points, the camera test, and who has seen what |
//! | [`thermal_power`] | camera-face temperature and battery charge |
//! | [`random`] | seeded streams, random directions, Gaussian noise |

pub mod attitude;
pub mod chief;
pub mod constants;
pub mod cwh;
pub mod docking;
pub mod inspection;
pub mod orbit;
pub mod random;
pub mod sun;
pub mod thermal_power;
