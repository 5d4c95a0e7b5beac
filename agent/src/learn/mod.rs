//! Learned autonomy: hierarchical waypoint planning + a neural-network
//! control system, trained in Rust, shipped as policy files.
//!
//! * [`env`]: the reference translational inspection task (Gymnasium-style,
//!   vectorised; and its multi-agent variant) on the dynamics server's
//!   own physics;
//! * [`env6`]: the 6-DOF inspection task (body camera, reaction wheels,
//!   torque actions);
//! * [`flat`]: end-to-end PPO policies on `inspection` and
//!   `inspection-6dof`, the comparison for the hierarchical sets;
//! * [`nncs`]: the low-level NNCS's observation and action, and its
//!   `waypoint` training task (RTA in the loop, intervention penalty);
//! * [`docking`]: the reference docking task and its evaluation;
//! * [`planner`]: the high-level planner's candidate features, decision
//!   log and network specs;
//! * [`mlp`]: the small tanh MLP with backpropagation and Adam;
//! * [`ppo`]: PPO, multi-discrete ([`ppo::Ppo`]) and Gaussian
//!   ([`ppo::GaussianPpo`]);
//! * [`dqn`]: double DQN with an action-in Q-network;
//! * [`policy`]: safetensors weights + manifest, spec and hash checks;
//! * [`train`]: objectives, training of both levels on full missions, and
//!   the evaluation `halo eval` prints.

pub mod docking;
pub mod dqn;
pub mod env;
pub mod env6;
pub mod flat;
pub mod mlp;
pub mod nncs;
pub mod planner;
pub mod policy;
pub mod ppo;
pub mod train;
