//! `halo eval`: evaluate a policy set or a classical controller over
//! seeded episodes, in process (the work is the learning crate's,
//! [`halo_learn::evaluate`]).

use crate::args::{controllers, eval_tasks, tumble_modes};
use clap::Args;
use halo_learn::{EvalRequest, Task};
use halo_physics::chief::TumbleMode;
use halo_proto::ControllerKind;
use halo_world::Scenario;
use std::path::PathBuf;
use std::process::ExitCode;

/// `halo eval`: seeded missions flown in this process by the real flight
/// software (RTA on by default), e.g.
///
///   halo eval --policy balanced --task inspection-multi --episodes 100 --seed 1 --json
///   halo eval --controller baseline --task inspection-multi --episodes 100
///   halo eval --controller nmt --task inspection --tumble chaotic
#[derive(Debug, Args)]
#[command(
    verbatim_doc_comment,
    after_help = "Examples:\n  \
halo eval --policy balanced --task inspection-multi --episodes 100 --seed 1000 --json\n  \
halo eval --controller baseline --task inspection-multi --episodes 100 --seed 1000\n  \
halo eval --controller nmt --task inspection --tumble chaotic\n  \
halo eval --policy docking --task docking --episodes 100\n  \
halo eval --policy balanced --task waypoint      # the NNCS alone vs a hand-written CW law\n  \
halo eval --policy balanced --until time --per-episode b.jsonl; halo eval --controller nmt --until time --per-episode n.jsonl; \
halo compare b.jsonl n.jsonl\n\n\
Exit status: 1 when a hard constraint was breached on the true state in any episode (`ok`: false:\n\
a collision, the crash radius, the Δv budget; for docking a crash or a speed-limit violation)."
)]
pub struct EvalArgs {
    /// Policy set (name under models/, or a directory); implies --controller nncs.
    #[arg(long)]
    pub policy: Option<String>,
    /// Controller: nncs (the scenario's policy), baseline, nmt or none.
    #[arg(long, value_parser = controllers())]
    pub controller: Option<ControllerKind>,
    #[arg(long, value_parser = eval_tasks(), default_value = "inspection-multi")]
    pub task: Task,
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Episode k flies mission seed S + k.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Deputies (default: 3 for inspection-multi, else 1).
    #[arg(long)]
    pub agents: Option<u32>,
    #[arg(long, value_parser = tumble_modes())]
    pub tumble: Option<TumbleMode>,
    /// RTA set: multi (default), inspection-1v1 or off.
    #[arg(long)]
    pub rta: Option<String>,
    /// Scenario TOML to start from (default: the built-in reference scenario).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Set a scenario field as `halo up --set` does, e.g.
    /// `--set sensors.position_sigma_m=1` (mission tasks only).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Store the result in the policy's manifest (metrics.<task>).
    #[arg(long)]
    pub write_metrics: bool,
    /// Also write every episode's outcome to FILE, one JSON object per line
    /// in seed order (for paired comparisons on the same seeds: `halo compare`).
    #[arg(long, value_name = "FILE")]
    pub per_episode: Option<PathBuf>,
    /// End each episode at the coverage target (`coverage`), or fly every one
    /// to the time limit (`time`: then coverage separates controllers).
    #[arg(long, value_enum, default_value_t = UntilArg::Coverage)]
    pub until: UntilArg,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UntilArg {
    Coverage,
    Time,
}

pub fn run(a: EvalArgs) -> anyhow::Result<ExitCode> {
    let req = EvalRequest {
        policy: a.policy,
        controller: a.controller,
        task: a.task,
        episodes: a.episodes,
        seed: a.seed,
        agents: a.agents,
        tumble: a.tumble,
        rta: a.rta,
        scenario: (a.scenario.is_some() || !a.set.is_empty())
            .then(|| Scenario::load_with(a.scenario.as_deref(), &a.set))
            .transpose()?,
        write_metrics: a.write_metrics.then(super::provenance),
        per_episode: a.per_episode,
        until: match a.until {
            UntilArg::Coverage => halo_learn::metrics::Until::Coverage,
            UntilArg::Time => halo_learn::metrics::Until::Time,
        },
    };
    let report = if a.json {
        halo_learn::evaluate(&req, &halo_learn::Quiet)?
    } else {
        halo_learn::evaluate(&req, &crate::progress::Bars::default())?
    };
    if a.json {
        println!("{}", report.value);
    } else {
        println!("{}", report.human);
    }
    // A hard breach on the true state fails the run (tasks without one, e.g. waypoint, carry no `ok`).
    Ok(
        if report.value.get("ok").and_then(|v| v.as_bool()) == Some(false) {
            ExitCode::FAILURE
        } else {
            ExitCode::SUCCESS
        },
    )
}
