//! Argument groups and value parsers several subcommands share: the
//! scenario flags every role takes, and parsers for the compute crates'
//! enums (which do not depend on clap).

use clap::Args;
use halo_physics::chief::TumbleMode;
use halo_proto::ControllerKind;
use halo_world::scenario::{ClockMode, Scenario, Task, TranslationModel};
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

pub fn mission_tasks() -> impl clap::builder::TypedValueParser<Value = Task> {
    choice(&Task::ALL, Task::as_str, Task::help)
}

pub fn models() -> impl clap::builder::TypedValueParser<Value = TranslationModel> {
    choice(
        &TranslationModel::ALL,
        TranslationModel::as_str,
        TranslationModel::help,
    )
}

pub fn eval_tasks() -> impl clap::builder::TypedValueParser<Value = halo_learn::Task> {
    use halo_learn::Task;
    choice(&Task::ALL, Task::as_str, Task::help)
}

pub fn train_tasks() -> impl clap::builder::TypedValueParser<Value = halo_learn::TrainTask> {
    use halo_learn::TrainTask;
    choice(&TrainTask::ALL, TrainTask::as_str, TrainTask::help)
}

pub fn train_algos() -> impl clap::builder::TypedValueParser<Value = halo_learn::TrainAlgo> {
    use halo_learn::TrainAlgo;
    choice(&TrainAlgo::ALL, TrainAlgo::as_str, TrainAlgo::help)
}

/// Scenario file plus the overrides every role accepts.
#[derive(Debug, Clone, Args)]
pub struct ScenarioArgs {
    /// Scenario TOML file (default: the built-in reference scenario; see `halo scenario default`).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Start from the task's built-in scenario instead of a file:
    /// `inspection` (the default scenario) or `docking` (scenarios/docking.toml:
    /// one deputy, policy `docking`, RTA `docking`). A scenario file sets
    /// `mission.task` itself.
    #[arg(long, value_parser = mission_tasks(), conflicts_with = "scenario")]
    pub task: Option<Task>,
    /// Set any scenario field, e.g. `--set sensors.position_sigma_m=1`,
    /// `--set rta.params.speed_limit.v0_mps=0.3` or
    /// `--set 'initial.deputy=[{id=1, state=[60,0,0,0,0,0]}]'` (the value is
    /// TOML; a bare word is a string). Applied after the file, before the
    /// flags below; repeat it for several fields.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Number of deputies (≥ 1).
    #[arg(long, value_name = "N")]
    pub agents: Option<u32>,
    /// Clock: `lockstep` (deterministic), `lockstep:PACE` (the same ticks,
    /// no faster than PACE × the wall clock: slow enough to command) or
    /// `realtime[:FACTOR]` (wall clock × FACTOR).
    #[arg(long, value_name = "MODE", value_parser = parse_clock)]
    pub clock: Option<(ClockMode, Option<f64>)>,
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
    /// RTA constraint set on every deputy: `multi`, `inspection-1v1`, `docking` (the docking task), or `off` (no safety filter).
    #[arg(long, value_name = "SET")]
    pub rta: Option<String>,
}

/// `lockstep`, `lockstep:PACE`, `realtime`, `realtime:FACTOR`: the mode
/// and its number (a lockstep's pace, none: unpaced; a real-time factor).
pub fn parse_clock(s: &str) -> Result<(ClockMode, Option<f64>), String> {
    let number = |what: &str, f: &str| -> Result<f64, String> {
        let v: f64 = f
            .parse()
            .map_err(|_| format!("{what} {f:?} is not a number"))?;
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(format!("{what} must be > 0, got {v}"))
        }
    };
    match s.split_once(':') {
        None if s == "lockstep" => Ok((ClockMode::Lockstep, None)),
        None if s == "realtime" => Ok((ClockMode::Realtime, Some(1.0))),
        Some(("lockstep", f)) => Ok((ClockMode::Lockstep, Some(number("lockstep pace", f)?))),
        Some(("realtime", f)) => Ok((ClockMode::Realtime, Some(number("realtime factor", f)?))),
        _ => Err(format!(
            "unknown clock {s:?}; expected lockstep, lockstep:PACE, realtime or realtime:FACTOR"
        )),
    }
}

impl ScenarioArgs {
    /// Load the scenario, apply `--set` and then the flags, validate.
    pub fn resolve(&self) -> anyhow::Result<Scenario> {
        let mut sc = match self.task {
            Some(t) => t.preset(&self.set)?,
            None => Scenario::load_with(self.scenario.as_deref(), &self.set)?,
        };
        if let Some(n) = self.agents {
            anyhow::ensure!(
                n >= 1,
                "--agents must be ≥ 1 (a mission needs a deputy to fly)"
            );
            sc.agents.count = n;
        }
        match self.clock {
            Some((ClockMode::Lockstep, pace)) => {
                sc.clock.mode = ClockMode::Lockstep;
                sc.clock.lockstep_pace = pace;
            }
            Some((ClockMode::Realtime, factor)) => {
                sc.clock.mode = ClockMode::Realtime;
                sc.clock.factor = factor.unwrap_or(1.0);
            }
            None => {}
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clocks_parse_with_their_pace_or_factor_and_bad_ones_say_why() {
        assert_eq!(parse_clock("lockstep"), Ok((ClockMode::Lockstep, None)));
        assert_eq!(
            parse_clock("lockstep:50"),
            Ok((ClockMode::Lockstep, Some(50.0)))
        );
        assert_eq!(
            parse_clock("realtime"),
            Ok((ClockMode::Realtime, Some(1.0)))
        );
        assert_eq!(
            parse_clock("realtime:20"),
            Ok((ClockMode::Realtime, Some(20.0)))
        );
        assert!(parse_clock("lockstep:0")
            .unwrap_err()
            .contains("lockstep pace must be > 0"));
        assert!(parse_clock("realtime:x")
            .unwrap_err()
            .contains("not a number"));
        assert!(parse_clock("fast").unwrap_err().contains("lockstep:PACE"));
    }
}
