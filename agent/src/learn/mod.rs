//! Learned autonomy.
//!
//! * [`env`]: training environments (Gymnasium-style, vectorised) on the
//!   same physics code as the dynamics server;
//! * [`mlp`]: the small tanh MLP with backpropagation and Adam that the
//!   learners train and the agent runs;
//! * [`ppo`]: PPO for discrete actions (clipped surrogate, GAE, entropy
//!   bonus), smoke-tested on a double integrator.
//!
//! DQN, the hierarchical planner, shipped policies and `halo train` /
//! `halo eval` build on these (not yet in this release).

pub mod docking;
pub mod dqn;
pub mod env;
pub mod mlp;
pub mod nncs;
pub mod planner;
pub mod policy;
pub mod ppo;
pub mod train;
