//! `halo scenario`: print the commented default scenario, or check a file.

use clap::{Args, Subcommand};
use halo_world::scenario::{Scenario, DEFAULT_SCENARIO_TOML};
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
    /// Check a scenario file (its RTA parameters too) and print it fully resolved.
    Check {
        file: PathBuf,
        /// Override fields as `halo up --set` does.
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
    },
}

pub fn run(args: ScenarioArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        ScenarioCommand::Default => {
            print!("{DEFAULT_SCENARIO_TOML}");
        }
        ScenarioCommand::Check { file, set } => {
            let sc = Scenario::load_with(Some(&file), &set)?;
            halo_flight::safety::build_rta(&sc)?;
            print!("{}", sc.to_toml());
            eprintln!("{}: ok", file.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
