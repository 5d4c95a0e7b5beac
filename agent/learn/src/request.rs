//! What a training run is asked to do: the options of `halo train`
//! ([`TrainRequest`]), checked against each other before anything runs.

use crate::error::{ensure, LearnError};
use crate::objective::{Objective, OBJECTIVES};
use crate::store::existing;
use halo_flight::policy::planner::validate_hop_times;
use halo_physics::chief::TumbleMode;
use std::path::PathBuf;

/// What a training run learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrainTask {
    /// Low level: fly to commanded viewpoints on time (the `nncs` network).
    Waypoint,
    /// High level: choose viewpoints in multi-deputy inspection missions (the `planner` network).
    InspectionMulti,
    /// Dock with the chief under the speed limit (the `docking` network).
    Docking,
    /// Flat comparison: one PPO network flies the whole single-deputy
    /// translational inspection (the `inspection` network).
    Inspection,
    /// Flat comparison: one PPO network flies thrust and reaction-wheel
    /// torque of the 6-DOF inspection (the `inspection-6dof` network).
    Inspection6dof,
}

impl TrainTask {
    pub const ALL: [TrainTask; 5] = [
        TrainTask::Waypoint,
        TrainTask::InspectionMulti,
        TrainTask::Docking,
        TrainTask::Inspection,
        TrainTask::Inspection6dof,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            TrainTask::Waypoint => "waypoint",
            TrainTask::InspectionMulti => "inspection-multi",
            TrainTask::Docking => "docking",
            TrainTask::Inspection => "inspection",
            TrainTask::Inspection6dof => "inspection-6dof",
        }
    }

    /// One line on the task (for command-line help).
    pub fn help(self) -> &'static str {
        match self {
            TrainTask::Waypoint => {
                "Low level: fly to commanded viewpoints on time (trains the `nncs` network)"
            }
            TrainTask::InspectionMulti => {
                "High level: choose viewpoints in multi-deputy inspection missions (trains the `planner` network)"
            }
            TrainTask::Docking => {
                "Dock with the chief under the speed limit (trains the `docking` network of a docking policy)"
            }
            TrainTask::Inspection => {
                "Flat comparison: one PPO network flies the whole single-deputy translational inspection (reference reward, 10 s steps; trains the `inspection` network)"
            }
            TrainTask::Inspection6dof => {
                "Flat comparison: one PPO network flies thrust and reaction-wheel torque of the 6-DOF inspection (body camera; trains the `inspection-6dof` network)"
            }
        }
    }

    /// The policy kind its network belongs to (the manifest's `task`).
    pub fn policy_kind(self) -> &'static str {
        match self {
            TrainTask::Waypoint | TrainTask::InspectionMulti => "inspection-multi",
            TrainTask::Docking => "docking",
            TrainTask::Inspection => "inspection",
            TrainTask::Inspection6dof => "inspection-6dof",
        }
    }
}

/// The learning algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrainAlgo {
    Ppo,
    Dqn,
}

impl TrainAlgo {
    pub const ALL: [TrainAlgo; 2] = [TrainAlgo::Ppo, TrainAlgo::Dqn];

    pub fn as_str(self) -> &'static str {
        match self {
            TrainAlgo::Ppo => "ppo",
            TrainAlgo::Dqn => "dqn",
        }
    }

    pub fn help(self) -> &'static str {
        match self {
            TrainAlgo::Ppo => "Proximal policy optimisation (the NNCS, docking, flat policies)",
            TrainAlgo::Dqn => "Double DQN with replay (the planner)",
        }
    }
}

/// One training run: the options of `halo train` (errors name them as
/// its flags).
#[derive(Debug, Clone)]
pub struct TrainRequest {
    pub task: TrainTask,
    pub algo: TrainAlgo,
    /// PPO: environment steps (1 s each). DQN: planner decisions (one hop each).
    pub steps: u64,
    pub seed: u64,
    /// The policy directory to create or update.
    pub out: PathBuf,
    /// Reward weighting: one of [`OBJECTIVES`].
    pub objective: String,
    /// Continue from the checkpoint in `out`, if there is one.
    pub resume: bool,
    /// Waypoint only: a continuous-action (Gaussian) PPO policy, for comparison.
    pub continuous: bool,
    /// Checkpoint every this many updates (PPO) or mission batches (DQN).
    pub checkpoint_every: u64,
    /// DQN gradient steps per new decision.
    pub grad_steps_per_decision: u64,
    /// DQN: fly this policy set's NNCS (copied into `out`).
    pub nncs_from: Option<PathBuf>,
    /// DQN: hop durations the planner chooses among, s. Waypoint: the hop
    /// durations the NNCS trains on.
    pub hop_times: Option<Vec<f64>>,
    /// DQN: deputies per mission, cycled mission by mission.
    pub agents: Vec<u32>,
    /// DQN and flat tasks: chief tumble mode.
    pub tumble: Option<TumbleMode>,
    /// Flat tasks: RTA set in the loop.
    pub rta: Option<String>,
    /// Docking: weight of the RTA-intervention penalty.
    pub rta_weight: Option<f64>,
    /// Docking: weight of the penalty on speed within the training margin of the limit.
    pub margin_weight: Option<f64>,
    /// Docking: how far inside the limit the training loop's filter holds the deputy, m/s.
    pub rta_margin: Option<f64>,
    /// Waypoint: weight of the penalty on a free drift into the crash radius.
    pub drift_weight: Option<f64>,
    /// Waypoint: draw only hops whose free-drift transfer clears the chief by this, m.
    pub min_pass: Option<f64>,
    /// Waypoint: radius the drift penalty guards, m (default the crash radius).
    pub drift_radius: Option<f64>,
    /// Waypoint: the drift penalty's longest look-ahead, s (default 600).
    pub drift_horizon: Option<f64>,
    /// PPO: learner settings over the task's preset, `KEY=VALUE` each
    /// (see [`crate::objective::PPO_KEYS`]).
    pub ppo: Vec<String>,
    /// Stop after this many rows of the training log (PPO updates, DQN
    /// mission batches), with every schedule as for the whole training, and
    /// store nothing: the replay that checks a shipped log
    /// (`halo policies --verify`).
    pub replay_rows: Option<u64>,
}

impl TrainRequest {
    /// The objective, once every option has been checked against the task.
    pub(crate) fn check(&self) -> Result<Objective, LearnError> {
        let a = self;
        let mut obj = Objective::preset(&a.objective).ok_or_else(|| {
            LearnError::Invalid(format!(
                "unknown objective {:?}; expected one of {}",
                a.objective,
                OBJECTIVES.join(", ")
            ))
        })?;
        ensure(a.steps >= 1, || "--steps must be ≥ 1".into())?;
        let flat = matches!(a.task, TrainTask::Inspection | TrainTask::Inspection6dof);
        ensure(a.rta.is_none() || flat, || {
            "--rta is for the flat tasks (inspection, inspection-6dof); waypoint trains with inspection-1v1 and docking with docking in the loop".into()
        })?;
        if let Some(h) = &a.hop_times {
            ensure(
                matches!(a.task, TrainTask::Waypoint | TrainTask::InspectionMulti),
                || {
                    "--hop-times is for --task waypoint (the hop times the NNCS trains on) and --task inspection-multi (those the planner chooses among)".into()
                },
            )?;
            validate_hop_times(h).map_err(|e| LearnError::Invalid(format!("--hop-times: {e}")))?;
            if a.task == TrainTask::Waypoint {
                obj.nncs.hop_times_s = h.clone();
            }
        }
        ensure(a.ppo.is_empty() || a.algo == TrainAlgo::Ppo, || {
            "--ppo sets the learner of the PPO tasks (waypoint, docking, inspection, inspection-6dof), not of --algo dqn".into()
        })?;
        ensure(
            !a.continuous || matches!(a.task, TrainTask::Waypoint | TrainTask::Inspection),
            || {
                "--continuous is for --task waypoint (a comparison NNCS) and --task inspection (the reference's continuous thrust)".into()
            },
        )?;
        ensure(!(a.continuous && a.resume), || {
            "--continuous training has no checkpoint to --resume from".into()
        })?;
        ensure(!(a.continuous && a.rta.is_some()), || {
            "--continuous trains without an RTA in the loop".into()
        })?;
        // Refused here, before anything is created or trained.
        let mut cfg = crate::ppo::PpoConfig::default();
        crate::objective::apply_ppo_overrides(&mut cfg, &a.ppo, a.steps)?;
        ensure(
            !a.continuous
                || (cfg.adv_norm == crate::ppo::AdvNorm::Minibatch
                    && cfg.lr_decay_steps.is_none()
                    && !cfg.batched),
            || {
                "--continuous (Gaussian PPO) takes --ppo's widths, rollout, epochs, minibatch, gamma, lambda, clip, lr, ent, vf and max-grad-norm, not adv-norm, lr-schedule or batched".into()
            },
        )?;
        ensure(
            a.agents.is_empty() || a.task == TrainTask::InspectionMulti,
            || "--agents is for --task inspection-multi (the planner's missions)".into(),
        )?;
        // The reward settings a task takes from its own flags, each with its
        // range and unit.
        let nncs = " (the NNCS)";
        let crash = halo_physics::constants::CRASH_RADIUS_M;
        for (flag, value, task, hint, (lo, hi), unit) in [
            (
                "--rta-weight",
                a.rta_weight,
                TrainTask::Docking,
                "; the NNCS and the planner take theirs from --objective",
                (0.0, 100.0),
                "",
            ),
            (
                "--margin-weight",
                a.margin_weight,
                TrainTask::Docking,
                "",
                (0.0, 100.0),
                "",
            ),
            // Below the 0.2 m/s the limit allows at the port.
            (
                "--rta-margin",
                a.rta_margin,
                TrainTask::Docking,
                " (the filter in its training loop)",
                (0.0, 0.15),
                " m/s",
            ),
            (
                "--drift-weight",
                a.drift_weight,
                TrainTask::Waypoint,
                nncs,
                (0.0, 100.0),
                "",
            ),
            (
                "--min-pass",
                a.min_pass,
                TrainTask::Waypoint,
                nncs,
                (0.0, 100.0),
                "",
            ),
            (
                "--drift-radius",
                a.drift_radius,
                TrainTask::Waypoint,
                nncs,
                (crash, 100.0),
                " m",
            ),
            (
                "--drift-horizon",
                a.drift_horizon,
                TrainTask::Waypoint,
                nncs,
                (1.0, 10_000.0),
                " s",
            ),
        ] {
            let Some(w) = value else { continue };
            ensure(a.task == task, || {
                format!("{flag} is for --task {}{hint}", task.as_str())
            })?;
            ensure(w.is_finite() && (lo..=hi).contains(&w), || {
                format!("{flag} must be in [{lo}, {hi}]{unit}, got {w}")
            })?;
        }
        let nncs_cfg = &mut obj.nncs;
        for (value, field) in [
            (a.drift_weight, &mut nncs_cfg.drift_weight),
            (a.min_pass, &mut nncs_cfg.min_pass_m),
            (a.drift_radius, &mut nncs_cfg.drift_radius_m),
            (a.drift_horizon, &mut nncs_cfg.drift_horizon_s),
        ] {
            if let Some(v) = value {
                *field = v;
            }
        }
        let kind = a.task.policy_kind();
        if let Some((m, _)) = existing(&a.out)? {
            ensure(m.task == kind, || {
                format!(
                    "{} holds a policy of task {}; train this {kind} network into another --out directory",
                    a.out.display(),
                    m.task
                )
            })?;
        }
        Ok(obj)
    }
}
