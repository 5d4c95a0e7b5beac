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
//! * [`objective`]: the reward weighting of a policy set and the learners'
//!   settings;
//! * [`request`], [`train`]: what a training run is asked, and the
//!   orchestration (one request trains one network:
//!   checkpoints, CSV log, manifest); [`planner`]: the planner's DQN on full
//!   missions;
//! * [`eval`]: seeded evaluation episodes and the metrics `halo eval`
//!   prints; [`metrics`]: the milestones that separate controllers and the
//!   paired sign test;
//! * [`store`], [`checkpoint`]: policy directories and training
//!   checkpoints; [`progress`]: progress reporting; [`error`]: what can fail.
//!
//! Any front end (the `halo` command line, a Python binding) trains and
//! evaluates through [`train::train`] and [`eval::evaluate`].

pub mod checkpoint;
pub mod docking;
pub mod dqn;
pub mod env;
pub mod env6;
pub mod error;
pub mod eval;
pub mod flat;
pub mod metrics;
pub mod mlp;
pub mod objective;
pub mod planner;
pub mod ppo;
pub mod progress;
pub mod request;
pub mod rta_in_loop;
pub mod store;
pub mod train;
pub mod waypoint;

pub use error::LearnError;
pub use eval::{evaluate, EvalReport, EvalRequest, Task};
pub use progress::{Progress, Quiet};
pub use request::{TrainAlgo, TrainRequest, TrainTask};
pub use store::Provenance;
pub use train::train;
