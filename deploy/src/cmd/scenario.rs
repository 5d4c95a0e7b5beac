//! `halo scenario`: print the commented default scenario or the docking
//! preset, check a file, or print what happens on a loss (`loss`).

use clap::{Args, Subcommand};
use halo_world::scenario::{Scenario, DEFAULT_SCENARIO_TOML, DOCKING_SCENARIO_TOML};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct ScenarioArgs {
    #[command(subcommand)]
    pub command: ScenarioCommand,
}

#[derive(Debug, Subcommand)]
pub enum ScenarioCommand {
    /// Print the commented default scenario (every field, unit and default).
    Default,
    /// Print the docking preset (`halo up --task docking`): what differs
    /// from the default for the reference docking task.
    Docking,
    /// Check a scenario file (its RTA parameters too) and print it fully resolved.
    Check {
        file: PathBuf,
        /// Override fields as `halo up --set` does.
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
    },
    /// What happens when a link, a process or the plant is lost: detected
    /// by what, after how long, and what is done, with this scenario's
    /// numbers (default: the built-in scenario).
    Loss {
        file: Option<PathBuf>,
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
        /// The zenoh lease the mission runs with (`--lease-ms`).
        #[arg(long, default_value_t = 10_000)]
        lease_ms: u64,
        /// One JSON array of rows instead of the Markdown table.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: ScenarioArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        ScenarioCommand::Default => {
            print!("{DEFAULT_SCENARIO_TOML}");
        }
        ScenarioCommand::Docking => {
            print!("{DOCKING_SCENARIO_TOML}");
        }
        ScenarioCommand::Check { file, set } => {
            let sc = Scenario::load_with(Some(&file), &set)?;
            halo_flight::safety::build_rta(&sc)?;
            print!("{}", sc.to_toml());
            eprintln!("{}: ok", file.display());
        }
        ScenarioCommand::Loss {
            file,
            set,
            lease_ms,
            json,
        } => {
            let sc = Scenario::load_with(file.as_deref(), &set)?;
            let rows = halo_agent::behaviour::table(&sc, lease_ms);
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", halo_agent::behaviour::markdown(&rows));
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
