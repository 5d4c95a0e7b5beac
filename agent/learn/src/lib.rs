//! # halo learned autonomy
//!
//! Hierarchical waypoint planning + a neural-network
//! control system, trained in Rust, shipped as policy files.
//!
//! * [`env`]: the reference translational inspection task (Gymnasium-style,
//!   vectorised; and its multi-agent variant) on the dynamics server's
//!   own physics;
//! * [`env6`]: the 6-DOF inspection task (body camera, reaction wheels,
//!   torque actions);
//! * [`flat`]: end-to-end PPO policies on `inspection` and
//!   `inspection-6dof`, the comparison for the hierarchical sets;
//! * [`waypoint`]: the NNCS's training task (RTA in the loop,
//!   intervention penalty); the NNCS's observation and action are the
//!   flight software's contract (`halo_flight::policy::nncs`);
//! * [`docking`]: the reference docking task and its evaluation;
//! * [`mlp`]: Glorot initialisation, backpropagation and Adam for the
//!   flight software's MLP;
//! * [`rta_in_loop`]: the flight RTA inside an environment's step;
//! * [`ppo`]: PPO, multi-discrete ([`ppo::Ppo`]) and Gaussian
//!   ([`ppo::GaussianPpo`]);
//! * [`dqn`]: double DQN with an action-in Q-network;
//! * [`train`]: objectives, training of both levels on full missions, and
//!   the evaluation `halo eval` prints.

pub mod docking;
pub mod dqn;
pub mod env;
pub mod env6;
pub mod flat;
pub mod mlp;
pub mod ppo;
pub mod rta_in_loop;
pub mod train;
pub mod waypoint;
