//! What a policy set optimises: the reward weighting of both levels
//! ([`Objective`]) and the learners' settings.

use crate::dqn::{Dqn, DqnConfig};
use crate::error::LearnError;
use crate::ppo::{AdvNorm, Ppo, PpoConfig};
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

/// The keys `halo train --ppo KEY=VALUE,…` sets, with what each takes.
pub const PPO_KEYS: [(&str, &str); 14] = [
    ("hidden", "hidden layer widths, e.g. 256x256"),
    ("n-steps", "environment steps per update"),
    ("epochs", "passes over each rollout"),
    ("minibatch", "samples per gradient step"),
    ("gamma", "discount per decision"),
    ("lambda", "GAE λ"),
    ("clip", "surrogate clip ε"),
    ("lr", "Adam learning rate"),
    ("lr-schedule", "constant, or linear (to 0 at --steps)"),
    ("ent", "entropy bonus weight"),
    ("vf", "value-loss weight"),
    ("max-grad-norm", "global gradient-norm clip"),
    (
        "adv-norm",
        "minibatch or batch: what advantages are standardised over",
    ),
    (
        "batched",
        "on or off: minibatch gradients as matrix products (faster on wide layers, not bit-identical)",
    ),
];

/// Apply `KEY=VALUE` overrides (see [`PPO_KEYS`]) to `cfg`, for a run of
/// `total_steps` environment steps (the linear schedule's end).
pub fn apply_ppo_overrides(
    cfg: &mut PpoConfig,
    overrides: &[String],
    total_steps: u64,
) -> Result<(), LearnError> {
    let keys = || PPO_KEYS.map(|(k, _)| k).join(", ");
    for item in overrides {
        let bad = |why: String| LearnError::Invalid(format!("--ppo {item}: {why}"));
        let (key, value) = item
            .split_once('=')
            .ok_or_else(|| bad(format!("expected KEY=VALUE with KEY one of {}", keys())))?;
        let (key, value) = (key.trim(), value.trim());
        let num = |lo: f64, hi: f64| -> Result<f64, LearnError> {
            let x: f64 = value
                .parse()
                .map_err(|_| bad(format!("{value:?} is not a number")))?;
            if x.is_finite() && (lo..=hi).contains(&x) {
                Ok(x)
            } else {
                Err(bad(format!("must be in [{lo}, {hi}]")))
            }
        };
        let count = |hi: usize| -> Result<usize, LearnError> {
            match value.parse::<usize>() {
                Ok(n) if (1..=hi).contains(&n) => Ok(n),
                _ => Err(bad(format!("expected a whole number in [1, {hi}]"))),
            }
        };
        match key {
            "hidden" => {
                let widths: Result<Vec<usize>, _> = value.split('x').map(str::parse).collect();
                cfg.hidden = match widths {
                    Ok(w)
                        if !w.is_empty()
                            && w.len() <= 4
                            && w.iter().all(|&n| (1..=1024).contains(&n)) =>
                    {
                        w
                    }
                    _ => {
                        return Err(bad(
                            "expected 1 to 4 widths in [1, 1024] joined by x, e.g. 256x256".into(),
                        ))
                    }
                };
            }
            "n-steps" => cfg.n_steps = count(1 << 20)?,
            "epochs" => cfg.epochs = count(1000)?,
            "minibatch" => cfg.minibatch = count(1 << 20)?,
            "gamma" => cfg.gamma = num(0.0, 1.0)?,
            "lambda" => cfg.gae_lambda = num(0.0, 1.0)?,
            "clip" => cfg.clip = num(0.0, 10.0)?,
            "lr" => cfg.lr = num(1e-9, 1.0)?,
            "lr-schedule" => {
                cfg.lr_decay_steps = match value {
                    "constant" => None,
                    "linear" => Some(total_steps),
                    _ => return Err(bad("expected constant or linear".into())),
                }
            }
            "ent" => cfg.ent_coef = num(0.0, 10.0)?,
            "vf" => cfg.vf_coef = num(0.0, 100.0)?,
            "max-grad-norm" => cfg.max_grad_norm = num(1e-6, 1e6)?,
            "adv-norm" => {
                cfg.adv_norm = match value {
                    "minibatch" => AdvNorm::Minibatch,
                    "batch" => AdvNorm::Batch,
                    _ => return Err(bad("expected minibatch or batch".into())),
                }
            }
            "batched" => {
                cfg.batched = match value {
                    "on" => true,
                    "off" => false,
                    _ => return Err(bad("expected on or off".into())),
                }
            }
            _ => return Err(bad(format!("unknown key; expected one of {}", keys()))),
        }
    }
    Ok(())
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
    fn ppo_overrides_set_what_they_name_and_refuse_the_rest() {
        let mut cfg = flat_ppo_config(1);
        let items: Vec<String> = [
            "hidden=256x256",
            "n-steps=1500",
            "epochs=30",
            "minibatch=1500",
            "lambda=0.928544",
            "clip=0.3",
            "lr=5e-5",
            "lr-schedule=linear",
            "ent=0",
            "vf=1",
            "max-grad-norm=10",
            "adv-norm=batch",
            "gamma=0.99",
            "batched=on",
        ]
        .map(String::from)
        .to_vec();
        apply_ppo_overrides(&mut cfg, &items, 5_000_000).unwrap();
        assert_eq!(cfg.hidden, vec![256, 256]);
        assert_eq!((cfg.n_steps, cfg.epochs, cfg.minibatch), (1500, 30, 1500));
        assert_eq!((cfg.gae_lambda, cfg.clip, cfg.lr), (0.928544, 0.3, 5e-5));
        assert_eq!(
            (cfg.ent_coef, cfg.vf_coef, cfg.max_grad_norm),
            (0.0, 1.0, 10.0)
        );
        assert_eq!(cfg.adv_norm, AdvNorm::Batch);
        assert!(cfg.batched);
        assert_eq!(cfg.lr_decay_steps, Some(5_000_000));
        // The linear schedule: full at the start, half way at half, 0 at the end.
        assert_eq!(cfg.lr_at(0), 5e-5);
        assert!((cfg.lr_at(2_500_000) - 2.5e-5).abs() < 1e-18);
        assert_eq!(cfg.lr_at(5_000_000), 0.0);
        assert_eq!(cfg.lr_at(9_000_000), 0.0);
        for bad in [
            "hidden=0x64",
            "lr=-1",
            "epochs=1.5",
            "adv-norm=episode",
            "lr",
            "warp=9",
            "gamma=1.5",
        ] {
            let e = apply_ppo_overrides(&mut flat_ppo_config(1), &[bad.to_string()], 10)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with(&format!("--ppo {bad}: ")), "{e}");
        }
        // None of them: the preset, with a constant rate.
        let mut same = flat_ppo_config(1);
        apply_ppo_overrides(&mut same, &[], 10).unwrap();
        assert_eq!(format!("{same:?}"), format!("{:?}", flat_ppo_config(1)));
        assert_eq!(same.lr_at(7), same.lr);
    }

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
