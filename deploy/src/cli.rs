//! Command-line interface of the `halo` binary.

use clap::{Args, Parser, Subcommand};
use halo_link::NetArgs;
use halo_physics::chief::TumbleMode;
use halo_proto::ControllerKind;
use halo_world::scenario::{ClockMode, Scenario, TranslationModel};
use std::path::PathBuf;

/// A clap value parser over an enum of a compute crate (which must not
/// depend on clap): its possible values and their help come from the
/// crate's own `ALL`, `as_str` and `help`.
fn choice<T: Copy + Send + Sync + 'static>(
    all: &'static [T],
    name: fn(T) -> &'static str,
    help: fn(T) -> &'static str,
) -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        all.iter()
            .map(|&t| PossibleValue::new(name(t)).help(help(t))),
    )
    .try_map(move |s: String| {
        all.iter()
            .copied()
            .find(|&t| name(t) == s)
            .ok_or_else(|| format!("unknown value {s:?}"))
    })
}

pub fn controllers() -> impl clap::builder::TypedValueParser<Value = ControllerKind> {
    choice(
        &ControllerKind::ALL,
        ControllerKind::as_str,
        ControllerKind::help,
    )
}

pub fn tumble_modes() -> impl clap::builder::TypedValueParser<Value = TumbleMode> {
    choice(&TumbleMode::ALL, TumbleMode::as_str, TumbleMode::help)
}

pub fn models() -> impl clap::builder::TypedValueParser<Value = TranslationModel> {
    choice(
        &TranslationModel::ALL,
        TranslationModel::as_str,
        TranslationModel::help,
    )
}

pub fn tasks() -> impl clap::builder::TypedValueParser<Value = halo_learn::train::Task> {
    use halo_learn::train::Task;
    choice(&Task::ALL, Task::as_str, Task::help)
}

#[derive(Debug, Parser)]
#[command(
    name = "halo",
    version,
    about = "Safe, supervised multi-satellite proximity operations",
    long_about = "halo runs deputy spacecraft around a chief: a dynamics server owns the physics, each deputy is its own \
process, and a ground station supervises them, all over zenoh.\n\n\
Start here:\n  halo up                      fly the default mission (3 deputies, lockstep) and print a summary\n  \
halo up --agents 5 --tumble chaotic\n  halo scenario default        print the commented default scenario\n\n\
Set RUST_LOG (e.g. RUST_LOG=halo_agent=debug) for more detail."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Launch a whole mission on this machine: dynamics server, ground station and N deputies as separate processes.
    Up(UpArgs),
    /// Run the dynamics server (plant-bus router, world, clock).
    Dynamics(DynamicsArgs),
    /// Run one deputy's flight software.
    Agent(AgentArgs),
    /// Ground station.
    Ground(GroundArgs),
    /// Benchmarks; each prints one JSON object on stdout with --json.
    Bench(BenchArgs),
    /// Print or check scenario files.
    Scenario(ScenarioCmd),
    /// Run time assurance: filter cases from stdin, read the constraints' help cards.
    Rta(RtaArgs),
    /// Train a policy set: its NNCS (`--task waypoint --algo ppo`), then its planner (`--task inspection-multi --algo dqn`).
    Train(TrainArgs),
    /// Evaluate a policy set or a classical controller over seeded episodes, in process (no zenoh).
    Eval(EvalArgs),
    /// List the policy sets found under models/ (or $HALO_MODELS) with their evaluation metrics.
    Policies {
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrainTask {
    /// Low level: fly to commanded viewpoints on time (trains the `nncs` network).
    Waypoint,
    /// High level: choose viewpoints in multi-deputy inspection missions (trains the `planner` network).
    InspectionMulti,
    /// Dock with the chief under the speed limit (trains the `docking` network of a docking policy).
    Docking,
    /// Flat comparison: one PPO network flies the whole single-deputy translational
    /// inspection (reference reward, 10 s steps; trains the `inspection` network).
    Inspection,
    /// Flat comparison: one PPO network flies thrust and reaction-wheel torque of
    /// the 6-DOF inspection (body camera; trains the `inspection-6dof` network).
    #[value(name = "inspection-6dof")]
    Inspection6dof,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrainAlgo {
    Ppo,
    Dqn,
}

/// `halo train`. A policy set is a directory (e.g. models/balanced); train
/// its NNCS first, then its planner, which flies every hop with that NNCS:
///
///   halo train --task waypoint --algo ppo --steps 1000000 --objective balanced --out models/balanced
///   halo train --task inspection-multi --algo dqn --steps 15000 --agents 1,2,3 --out models/balanced
///
/// Each writes a checkpoint every few updates (`--resume` continues from it
/// and its CSV log; a fresh run starts the log afresh), writes a CSV log
/// (train-<network>.csv) and updates manifest.json + weights.safetensors.
#[derive(Debug, Args)]
#[command(
    verbatim_doc_comment,
    after_help = "Examples (a policy set is a directory; train its NNCS first, then its planner):\n  \
halo train --task waypoint --algo ppo --steps 1000000 --objective balanced --out models/balanced\n  \
halo train --task inspection-multi --algo dqn --steps 15000 --objective balanced --agents 1,2,3 --out models/balanced\n  \
halo train --task inspection-multi --algo dqn --steps 12000 --objective fuel-saver --hop-times 1200,2400 \\\n      \
--agents 1,2,3 --nncs-from models/balanced --out models/fuel-saver\n  \
halo train --task docking --algo ppo --steps 3000000 --out models/docking\n\n\
Flat comparisons (one network from observation to action, the reference task and reward):\n  \
halo train --task inspection --algo ppo --steps 5000000 --out models/ppo-inspection\n  \
halo train --task inspection-6dof --algo ppo --steps 5000000 --rta inspection-1v1 --out models/ppo-6dof-rta\n\n\
Each run checkpoints (--resume continues), writes train-<net>.csv and updates manifest.json + weights.safetensors."
)]
pub struct TrainArgs {
    #[arg(long, value_enum)]
    pub task: TrainTask,
    #[arg(long, value_enum)]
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
    /// Waypoint task only: train a continuous-action (Gaussian) PPO policy for
    /// comparison and write its held-out evaluation to continuous-eval.json.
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
}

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
halo eval --policy balanced --task waypoint      # the NNCS alone vs a hand-written CW law"
)]
pub struct EvalArgs {
    /// Policy set (name under models/, or a directory); implies --controller nncs.
    #[arg(long)]
    pub policy: Option<String>,
    /// Controller: nncs (the scenario's policy), baseline, nmt or none.
    #[arg(long, value_parser = controllers())]
    pub controller: Option<ControllerKind>,
    #[arg(long, value_parser = tasks(), default_value = "inspection-multi")]
    pub task: halo_learn::train::Task,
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
    /// Store the result in the policy's manifest (metrics.<task>).
    #[arg(long)]
    pub write_metrics: bool,
    /// Also write every episode's outcome to FILE, one JSON object per line
    /// in seed order (for paired comparisons between policies on the same seeds).
    #[arg(long, value_name = "FILE")]
    pub per_episode: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct RtaArgs {
    #[command(subcommand)]
    pub command: RtaCommand,
}

#[derive(Debug, Subcommand)]
pub enum RtaCommand {
    /// Filter JSON lines from stdin, one per case:
    /// {"position":[x,y,z],"velocity":[vx,vy,vz],"sun":[sx,sy,sz],"u_des":[ux,uy,uz],"others":[{"position":[..],"velocity":[..]}]}
    /// (SI, Hill's frame; `sun` is the unit vector chief → sun; `others` optional). Writes one JSON line per case:
    /// {"u_act":[..],"intervened":bool,"active":[names],"fallback":bool,...}. A malformed line gets {"error":...} and the run continues.
    Filter {
        /// Constraint set: inspection-1v1, multi, docking or off.
        #[arg(long, default_value = "inspection-1v1")]
        set: String,
        /// Control step the command is held for, s.
        #[arg(long, default_value_t = 1.0)]
        dt: f64,
        /// Turn off the sampled-data guard (the one-step prediction that
        /// keeps a barrier from being crossed while the command is held),
        /// to compare case by case with the reference Python filter, which
        /// has none.
        #[arg(long)]
        no_guard: bool,
    },
    /// Print the help card of every constraint in a set: what it keeps, how, and its parameters with units and ranges.
    Constraints {
        #[arg(long, default_value = "multi")]
        set: String,
        #[arg(long)]
        json: bool,
    },
}

/// Scenario file plus the overrides every role accepts.
#[derive(Debug, Clone, Args)]
pub struct ScenarioArgs {
    /// Scenario TOML file (default: the built-in reference scenario; see `halo scenario default`).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Number of deputies.
    #[arg(long, value_name = "N")]
    pub agents: Option<u32>,
    /// Clock: `lockstep` (deterministic) or `realtime[:FACTOR]` (wall clock × FACTOR).
    #[arg(long, value_name = "MODE", value_parser = parse_clock)]
    pub clock: Option<(ClockMode, f64)>,
    /// Primary controller of every deputy.
    #[arg(long, value_parser = controllers())]
    pub controller: Option<ControllerKind>,
    /// Policy set of the nncs controller (name under models/, or a directory).
    #[arg(long, value_name = "NAME")]
    pub policy: Option<String>,
    /// Stop after this much simulated time, seconds.
    #[arg(long, value_name = "SECONDS")]
    pub max_time: Option<f64>,
    /// Master random seed.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Chief attitude mode.
    #[arg(long, value_parser = tumble_modes(), value_name = "MODE")]
    pub tumble: Option<TumbleMode>,
    /// Translational model: `cwh` (exact linear STM) or `j2` (two-body + J2 in ECI).
    #[arg(long, value_parser = models())]
    pub model: Option<TranslationModel>,
    /// RTA constraint set on every deputy: `multi`, `inspection-1v1`, or `off` (no safety filter).
    #[arg(long, value_name = "SET")]
    pub rta: Option<String>,
}

pub fn parse_clock(s: &str) -> Result<(ClockMode, f64), String> {
    match s.split_once(':') {
        None if s == "lockstep" => Ok((ClockMode::Lockstep, 1.0)),
        None if s == "realtime" => Ok((ClockMode::Realtime, 1.0)),
        Some(("realtime", f)) => {
            let factor: f64 = f
                .parse()
                .map_err(|_| format!("realtime factor {f:?} is not a number"))?;
            if factor > 0.0 && factor.is_finite() {
                Ok((ClockMode::Realtime, factor))
            } else {
                Err(format!("realtime factor must be > 0, got {factor}"))
            }
        }
        _ => Err(format!(
            "unknown clock {s:?}; expected lockstep, realtime or realtime:FACTOR"
        )),
    }
}

impl ScenarioArgs {
    /// Load the scenario and apply the overrides, then validate.
    pub fn resolve(&self) -> anyhow::Result<Scenario> {
        let mut sc = match &self.scenario {
            Some(p) => Scenario::load(p)?,
            None => Scenario::default(),
        };
        if let Some(n) = self.agents {
            sc.agents.count = n;
        }
        if let Some((mode, factor)) = self.clock {
            sc.clock.mode = mode;
            sc.clock.factor = factor;
        }
        if let Some(c) = self.controller {
            sc.agents.controller = c;
        }
        if let Some(p) = &self.policy {
            sc.agents.policy = p.clone();
        }
        if let Some(t) = self.max_time {
            sc.mission.max_time_s = t;
        }
        if let Some(s) = self.seed {
            sc.mission.seed = s;
        }
        if let Some(t) = self.tumble {
            sc.chief.tumble = t;
        }
        if let Some(m) = self.model {
            sc.dynamics.model = m;
        }
        if let Some(r) = &self.rta {
            sc.rta.set = r.clone();
        }
        sc.validate()?;
        Ok(sc)
    }
}

#[derive(Debug, Args)]
pub struct UpArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output folder for summary.json, world.json, telemetry and logs (default: runs/<UTC timestamp>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print summary.json on stdout instead of the human summary.
    #[arg(long)]
    pub json: bool,
    /// Zenoh namespace of this run (default: unique per run).
    #[arg(long)]
    pub mission: Option<String>,
    /// Zenoh lease, ms, for every process of the run.
    #[arg(long, default_value_t = 10_000)]
    pub lease_ms: u64,
}

#[derive(Debug, Args)]
pub struct DynamicsArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub net: NetArgs,
    /// Write world.json here when the mission ends.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct AgentArgs {
    /// Deputy id (≥ 1), unique in the mission.
    #[arg(long)]
    pub id: u32,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub net: NetArgs,
    /// Seconds to keep trying to reach the plant bus at start.
    #[arg(long, default_value_t = 30.0)]
    pub plant_patience_s: f64,
    /// Write agent-<id>.json (RTA statistics) here at exit.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct GroundArgs {
    #[command(subcommand)]
    pub command: GroundCommand,
}

#[derive(Debug, Subcommand)]
pub enum GroundCommand {
    /// Serve as the radio router and telemetry sink until stopped.
    Serve {
        #[command(flatten)]
        net: NetArgs,
        /// Write telemetry.jsonl and ground.json here.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Operator: show or retune a flying deputy's RTA through the running ground station.
    #[command(
        after_help = "Examples (mission and radio endpoint as `halo up` prints them):\n  \
        halo ground rta --mission M --radio tcp/127.0.0.1:PORT --deputy 2 show\n  \
        halo ground rta ... --deputy 2 set speed_limit v0_mps 0.3\n  \
        halo ground rta ... --deputy 2 disable sun_keep_out\n  \
        halo ground rta ... --deputy 2 priority passively_safe keep_in_zone ...\n\n\
        Exit status: 0 applied, 1 refused by the deputy (the reason is printed; nothing changed), \
        2 no answer or bad input.\n\
        `halo rta constraints` lists every constraint and parameter with units and ranges."
    )]
    Rta {
        #[command(flatten)]
        net: NetArgs,
        /// Deputy to command (required).
        #[arg(long, global = true)]
        deputy: Option<u32>,
        /// How long to wait for the deputy's answer, ms.
        #[arg(long, global = true, default_value_t = 5000, value_parser = clap::value_parser!(u32).range(1..=60_000))]
        timeout_ms: u32,
        /// Print the outcome as one JSON object.
        #[arg(long, global = true)]
        json: bool,
        #[command(subcommand)]
        action: RtaAction,
    },
}

#[derive(Debug, Clone, Subcommand)]
pub enum RtaAction {
    /// Print the deputy's RTA configuration: constraints in priority order, on/off, parameters.
    Show,
    /// Turn a soft constraint on.
    Enable { constraint: String },
    /// Turn a soft constraint off (hard constraints refuse).
    Disable { constraint: String },
    /// Set a constraint parameter (validated against its range; a bad value leaves the old one).
    Set {
        constraint: String,
        param: String,
        #[arg(allow_negative_numbers = true)]
        value: f64,
    },
    /// Reorder the soft constraints, highest priority (relaxed last) first; list every soft one.
    Priority {
        #[arg(required = true, num_args = 1..)]
        order: Vec<String>,
    },
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: BenchCommand,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Deputy-steps per second of the world models on one core (in process).
    Dynamics {
        /// Deputies in the world.
        #[arg(long, default_value_t = 16)]
        deputies: usize,
        /// Ticks per model.
        #[arg(long, default_value_t = 20_000)]
        ticks: u64,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Sensor-publish → actuator-command latency across processes over zenoh, and the lockstep tick rate.
    Loop {
        /// Deputy counts to measure, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1,4,16")]
        agents: Vec<u32>,
        /// Lockstep ticks per run.
        #[arg(long, default_value_t = 5_000)]
        ticks: u64,
        #[arg(long)]
        json: bool,
    },
    /// Single-agent inspection environment steps per second on one core (random discrete actions).
    /// NNCS forward pass (observation → thrust) time and heap allocations per call.
    Nncs {
        #[arg(long, default_value = "balanced")]
        policy: String,
        #[arg(long, default_value_t = 100_000)]
        calls: u64,
        #[arg(long)]
        json: bool,
    },
    Env {
        /// Environment steps to time.
        #[arg(long, default_value_t = 2_000_000)]
        steps: u64,
        /// Copies stepped together (a vectorised environment).
        #[arg(long, default_value_t = 16)]
        copies: usize,
        /// Chief tumble mode.
        #[arg(long, value_parser = tumble_modes(), default_value = "static-hill")]
        tumble: halo_physics::chief::TumbleMode,
        #[arg(long)]
        json: bool,
    },
    /// Time one RTA filter step over closed-loop episodes with unsafe primary controllers.
    Rta {
        /// Constraint set: inspection-1v1 or multi.
        #[arg(long, default_value = "inspection-1v1")]
        set: String,
        /// Deputies flying together (each filters its own command).
        #[arg(long, default_value_t = 1)]
        deputies: usize,
        /// Filter steps to time (at least), per channel.
        #[arg(long, default_value_t = 100_000)]
        steps: u64,
        /// Times to repeat the (deterministic) workload; `max_us_fastest_repeat`
        /// is the largest over steps of each step's fastest repeat, which
        /// filters out interruptions by the OS or the hypervisor.
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Args)]
pub struct ScenarioCmd {
    #[command(subcommand)]
    pub command: ScenarioCommand,
}

#[derive(Debug, Subcommand)]
pub enum ScenarioCommand {
    /// Print the commented default scenario (every field, unit and default).
    Default,
    /// Check a scenario file and print it fully resolved.
    Check { file: PathBuf },
}
