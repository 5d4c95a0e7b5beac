//! # halo run time assurance
//!
//! Every actuator command a deputy sends passes through [`Rta::filter`]:
//!
//! 1. **ASIF** (active set invariance filter): minimise ‖u − u_des‖² +
//!    Σ pᵢδᵢ² subject to the thrust box and one barrier row per
//!    constraint, ∇h·(f + g u) + α(h) ≥ −δᵢ. Hard constraints (collisions)
//!    never get slack; soft ones get slack weighted by the operator's
//!    priority rank (rank 1 is relaxed last).
//! 2. **Switching** (simplex): the fuel (Δv) limit latches a verified
//!    backup — entry into a closed natural-motion trajectory — when the
//!    predicted total would exceed the budget.
//! 3. **Fallback**: if the QP is infeasible or the solver fails, the
//!    command is never passed through: the braking backup flies instead and
//!    the decision says so.
//! 4. **Sampled-data guard**: the rows hold at the sample, but thrust is
//!    held for the step; a one-step CWH prediction catches a row that would
//!    be crossed before the next sample (the speed limit under thrust across
//!    the velocity) and blends the command toward coasting or braking.
//!
//! Every step returns a [`Decision`] that explains itself: intervened or
//! not, ‖u_act − u_des‖, the binding constraints with their h values, slack
//! used, solver path and time, fallback taken.
//!
//! Layout: [`state`] (what the RTA reads: the sensed state, peers, the
//! prediction model and the envelope), [`barrier`] (the common constraint
//! interface, rows and the class-κ function), [`params`] (named, validated
//! parameters), [`constraints`] (one module per constraint),
//! [`qp`] (exact small-QP solver and the clarabel formulation),
//! [`attitude`] (attitude kinematics and the pointing law), [`backup`]
//! (verified backup controllers), [`sets`] (named constraint sets),
//! [`filter`] (the filter itself), [`episode`] (closed-loop episodes on
//! the exact models: the proof-of-safety tests and the benchmark).
//!
//! This crate is pure computation and depends on no other halo crate than
//! `halo-physics`: the flight software, the training environments, the
//! ground's simulations and a Python binding all link the same filter.

pub mod attitude;
pub mod backup;
pub mod barrier;
pub mod constraints;
pub mod episode;
pub mod filter;
pub mod params;
pub mod qp;
pub mod sets;
pub mod state;

pub use barrier::{Barrier, Channel, Hardness};
pub use filter::{Config, ConstraintConfig, Decision, FuelLimit, Rta, RtaError, SolverPath};
pub use params::{Alpha, Param, ParamError};
pub use state::{FailedThrust, Limits, Model, Peer, RtaState};
