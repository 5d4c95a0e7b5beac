//! `halo train`: train one network of a policy set (the work is the
//! learning crate's, [`halo_learn::train`]).

use crate::args::{train_algos, train_tasks, tumble_modes};
use clap::Args;
use halo_learn::{TrainAlgo, TrainRequest, TrainTask};
use halo_physics::chief::TumbleMode;
use std::path::PathBuf;
use std::process::ExitCode;

/// `halo train`. A policy set is a directory (e.g. models/balanced); train
/// its NNCS first, then its planner, which flies every hop with that NNCS:
///
///   halo train --task waypoint --algo ppo --steps 1000000 --objective balanced --out models/balanced
///   halo train --task inspection-multi --algo dqn --steps 7000 --agents 1,2,3 --out models/balanced
///
/// Each writes a checkpoint every few updates (`--resume` continues from it
/// and its CSV log; a fresh run starts the log afresh), writes a CSV log
/// (train-<network>.csv) and updates manifest.json + weights.safetensors.
#[derive(Debug, Args)]
#[command(
    verbatim_doc_comment,
    after_help = "Examples (a policy set is a directory; train its NNCS first, then its planner):\n  \
halo train --task waypoint --algo ppo --steps 1000000 --objective balanced --out models/balanced\n  \
halo train --task inspection-multi --algo dqn --steps 7000 --objective balanced --agents 1,2,3 \\\n      \
--hop-times 300,600,1200,2400 --out models/balanced\n  \
halo train --task inspection-multi --algo dqn --steps 7000 --objective fuel-saver --agents 1,2,3 \\\n      \
--hop-times 300,600,1200,2400 --nncs-from models/balanced --out models/fuel-saver\n  \
halo train --task docking --algo ppo --steps 3000000 --out models/docking\n\n\
Flat comparisons (one network from observation to action, the reference task and reward):\n  \
halo train --task inspection --algo ppo --steps 5000000 --out models/ppo-inspection\n  \
halo train --task inspection-6dof --algo ppo --steps 5000000 --rta inspection-1v1 --out models/ppo-6dof-rta\n\n\
Each run checkpoints (--resume continues), writes train-<net>.csv and updates manifest.json + weights.safetensors."
)]
pub struct TrainArgs {
    #[arg(long, value_parser = train_tasks())]
    pub task: TrainTask,
    #[arg(long, value_parser = train_algos())]
    pub algo: TrainAlgo,
    /// PPO: environment steps (1 s each). DQN: planner decisions (one hop each).
    #[arg(long)]
    pub steps: u64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Policy directory to create or update.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Reward weighting: balanced, fuel-saver or fast.
    #[arg(long, default_value = "balanced")]
    pub objective: String,
    /// Continue from the checkpoint in --out, if there is one.
    #[arg(long)]
    pub resume: bool,
    /// Continuous-action (Gaussian) PPO. Waypoint: a comparison NNCS, whose
    /// held-out evaluation goes to continuous-eval.json (the flight software
    /// flies the discrete one). Inspection: the flat policy with the
    /// reference's continuous thrust, evaluated by `halo eval --task
    /// inspection` (it flies the mean).
    #[arg(long)]
    pub continuous: bool,
    /// Checkpoint every this many updates (PPO) or mission batches (DQN).
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u64,
    /// DQN gradient steps per new decision.
    #[arg(long, default_value_t = 4)]
    pub grad_steps_per_decision: u64,
    /// DQN: fly the NNCS of this policy set (copied into --out) instead of one trained in --out.
    #[arg(long, value_name = "DIR")]
    pub nncs_from: Option<PathBuf>,
    /// DQN: hop durations the planner chooses among, s (default 300,600,1200).
    /// Waypoint: the hop durations the NNCS trains on (same default).
    #[arg(long, value_delimiter = ',', value_name = "S,S,…")]
    pub hop_times: Option<Vec<f64>>,
    /// DQN: deputies per training mission (default 3). A list (e.g. 1,2,3)
    /// cycles through its counts mission by mission, so one planner learns
    /// to fly alone and in a fleet.
    #[arg(long, value_delimiter = ',', value_name = "K,K,…")]
    pub agents: Vec<u32>,
    /// DQN and flat tasks: chief tumble mode of the training episodes.
    #[arg(long, value_parser = tumble_modes())]
    pub tumble: Option<TumbleMode>,
    /// Flat tasks (inspection, inspection-6dof): RTA set in the training loop,
    /// e.g. inspection-1v1, with its intervention penalty (default off, the
    /// reference task). The waypoint and docking tasks always train with theirs.
    #[arg(long, value_name = "SET")]
    pub rta: Option<String>,
    /// Docking: weight of the RTA-intervention penalty, per step, on
    /// ‖u_act − u_des‖/u_max (default 0.1). Higher teaches the policy to keep
    /// the speed limit itself instead of leaning on the filter.
    #[arg(long, value_name = "W")]
    pub rta_weight: Option<f64>,
    /// Docking: weight of a penalty, per step, on speed above the limit less
    /// 0.05 m/s, per 0.1 m/s (default 0). It fires with the RTA in the loop
    /// (which holds the deputy only 0.01 m/s inside the limit), so the
    /// policy learns to keep the limit without the filter.
    #[arg(long, value_name = "W")]
    pub margin_weight: Option<f64>,
    /// Docking: how far inside the speed limit the filter in the training
    /// loop holds the deputy, M m/s, in [0, 0.15] (default 0.01, the flight
    /// software's margin); evaluation and flight keep 0.01. The idea: a
    /// policy that leans on a wider training filter overshoots less than the
    /// margin without it. Measured at 0.03 it overshot more (BENCHMARKS.md,
    /// without the RTA), so the shipped policy trains with the default.
    #[arg(long, value_name = "M")]
    pub rta_margin: Option<f64>,
    /// Waypoint: weight of a penalty, per step, while the deputy's free
    /// drift would enter --drift-radius (default the 15 m crash radius)
    /// before its arrival time (within --drift-horizon) (default 0). It fires with the
    /// RTA in the loop, which guards only the 10 m contact sphere.
    #[arg(long, value_name = "W")]
    pub drift_weight: Option<f64>,
    /// Waypoint: the radius the drift penalty guards, M metres from the
    /// chief, in [15, 100] (default 15, the crash radius). Wider, it fires
    /// on the near misses that come before a crash, which training sees
    /// far more often than crashes.
    #[arg(long, value_name = "M")]
    pub drift_radius: Option<f64>,
    /// Waypoint: how far ahead the drift penalty looks, at most S seconds,
    /// in [1, 10000] (default 600; never past the arrival time). Set to the
    /// longest hop, it fires from a hop's first step until its departure
    /// burn is flown, not only once the chief is near.
    #[arg(long, value_name = "S")]
    pub drift_horizon: Option<f64>,
    /// Waypoint: train only on hops whose free-drift transfer from the
    /// deputy passes at least M metres from the chief, the rule the planner
    /// flies by (guidance.min_pass_distance_m, 25 m) (default 0: any hop).
    #[arg(long, value_name = "M")]
    pub min_pass: Option<f64>,
    /// PPO tasks: learner settings over the task's preset, as
    /// KEY=VALUE[,KEY=VALUE…] (repeatable). Keys: hidden (widths, e.g.
    /// 256x256), n-steps, epochs, minibatch, gamma, lambda, clip, lr,
    /// lr-schedule (constant|linear, to 0 at --steps), ent, vf,
    /// max-grad-norm, adv-norm (minibatch|batch), batched (on|off: minibatch
    /// gradients as matrix products, faster on wide layers but not
    /// bit-identical to off). Recorded in the
    /// manifest's training command, so `halo policies --verify` replays it.
    #[arg(long, value_delimiter = ',', value_name = "KEY=VALUE,…")]
    pub ppo: Vec<String>,
}

impl TrainArgs {
    /// The learning crate's request for these arguments.
    pub fn request(self) -> TrainRequest {
        let a = self;
        TrainRequest {
            task: a.task,
            algo: a.algo,
            steps: a.steps,
            seed: a.seed,
            out: a.out,
            objective: a.objective,
            resume: a.resume,
            continuous: a.continuous,
            checkpoint_every: a.checkpoint_every,
            grad_steps_per_decision: a.grad_steps_per_decision,
            nncs_from: a.nncs_from,
            hop_times: a.hop_times,
            agents: a.agents,
            tumble: a.tumble,
            rta: a.rta,
            rta_weight: a.rta_weight,
            margin_weight: a.margin_weight,
            rta_margin: a.rta_margin,
            drift_weight: a.drift_weight,
            min_pass: a.min_pass,
            drift_radius: a.drift_radius,
            drift_horizon: a.drift_horizon,
            ppo: a.ppo,
            replay_rows: None,
        }
    }
}

pub fn run(a: TrainArgs) -> anyhow::Result<ExitCode> {
    let req = a.request();
    let line = halo_learn::train(
        &req,
        &super::provenance(),
        &crate::progress::Bars::default(),
    )?;
    eprintln!("{line}");
    Ok(ExitCode::SUCCESS)
}
