//! Learned autonomy: training environments (Gymnasium-style, on the same
//! physics code as the dynamics server). Policies, learners and evaluation
//! build on these.

pub mod env;
