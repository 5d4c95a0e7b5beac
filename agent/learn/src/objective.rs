//! What a policy set optimises: the reward weighting of both levels
//! ([`Objective`]) and the learners' settings.

use crate::dqn::{Dqn, DqnConfig};
use crate::ppo::{Ppo, PpoConfig};
use crate::waypoint::WaypointConfig;
use halo_flight::policy::nncs::{NNCS_HEADS, NNCS_OBS_LEN};
use halo_flight::policy::planner::PLANNER_FEAT_LEN;
use serde::{Deserialize, Serialize};

/// Reward weights of the planner (see [`halo_flight::policy::planner`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerReward {
    pub points_weight: f64,
    pub dv_weight: f64,
    pub time_weight: f64,
    pub rta_weight: f64,
    /// Per entry into the 15 m inspection crash radius.
    pub crash_weight: f64,
    pub success_bonus: f64,
}

/// A policy set's objective: how both levels trade coverage, Δv and time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    pub name: String,
    pub nncs: WaypointConfig,
    pub planner: PlannerReward,
}

pub const OBJECTIVES: [&str; 3] = ["balanced", "fuel-saver", "fast"];

impl Objective {
    /// The preset weighting `name` (one of [`OBJECTIVES`]).
    pub fn preset(name: &str) -> Option<Objective> {
        let (nncs_dv, dv, time) = match name {
            "balanced" => (0.5, 0.5, 0.01),
            "fuel-saver" => (1.0, 2.0, 0.003),
            "fast" => (0.3, 0.1, 0.05),
            _ => return None,
        };
        Some(Objective {
            name: name.into(),
            nncs: WaypointConfig {
                dv_weight: nncs_dv,
                ..WaypointConfig::default()
            },
            planner: PlannerReward {
                points_weight: 0.01,
                dv_weight: dv,
                time_weight: time,
                rta_weight: 0.05,
                crash_weight: 1.0,
                success_bonus: 1.0,
            },
        })
    }
}

/// PPO settings of the NNCS.
pub fn nncs_ppo_config(seed: u64) -> PpoConfig {
    PpoConfig {
        hidden: vec![64, 64],
        n_steps: 2048,
        minibatch: 256,
        epochs: 4,
        gamma: 0.995,
        lr: 1e-3,
        seed,
        ..PpoConfig::default()
    }
}

/// PPO settings of the flat inspection policies ([`crate::flat`]):
/// the NNCS's, discounted per 10 s policy step.
pub fn flat_ppo_config(seed: u64) -> PpoConfig {
    PpoConfig {
        gamma: 0.99,
        lr: 3e-4,
        ..nncs_ppo_config(seed)
    }
}

/// A fresh NNCS learner.
pub fn new_nncs(seed: u64) -> Ppo {
    Ppo::new(NNCS_OBS_LEN, &NNCS_HEADS, nncs_ppo_config(seed))
}

/// A fresh planner learner.
pub fn new_planner(seed: u64) -> Dqn {
    Dqn::new(
        PLANNER_FEAT_LEN,
        DqnConfig {
            seed,
            ..Default::default()
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objectives_differ_in_their_weights() {
        let b = Objective::preset("balanced").unwrap();
        let f = Objective::preset("fuel-saver").unwrap();
        let q = Objective::preset("fast").unwrap();
        assert!(
            f.planner.dv_weight > b.planner.dv_weight && b.planner.dv_weight > q.planner.dv_weight
        );
        assert!(q.planner.time_weight > b.planner.time_weight);
        assert!(Objective::preset("nope").is_none());
    }
}
