//! `halo dynamics`: the dynamics server (plant-bus router, world, clock).

use crate::args::ScenarioArgs;
use anyhow::Context;
use clap::Args;
use halo_link::NetArgs;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct DynamicsArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub net: NetArgs,
    /// Write world.json here when the mission ends, and the mission journal
    /// (world.journal: every input of the world, tick by tick) as it flies.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// If --out holds a mission journal, rebuild that world from it and fly
    /// on from its last tick (a restarted server; the deputies reconnect on
    /// their own). Without a journal there, start afresh.
    #[arg(long, requires = "out")]
    pub resume: bool,
    /// Mission secret (from `halo keys`): only a deputy's own process, holding the key derived from it, may command its spacecraft. Or set HALO_PLANT_SECRET. Without either the plant bus is open (warned).
    #[arg(long, value_name = "FILE")]
    pub plant_secret_file: Option<PathBuf>,
}

pub fn run(args: DynamicsArgs) -> anyhow::Result<ExitCode> {
    let sc = args.scenario.resolve()?;
    let secret = super::keys::load_secret(args.plant_secret_file.as_deref())?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let report = super::runtime()?.block_on(halo_dynamics::server::run(
        sc,
        &args.net,
        args.out.as_deref(),
        secret,
        args.resume,
        halo_link::shutdown_signal(),
    ))?;
    tracing::info!(
        reason = report.end_reason.as_str(),
        sim_time_s = report.sim_time_s,
        coverage = report.coverage_fraction,
        tick_rate_hz = report.timing.tick_rate_hz,
        "dynamics server stopped"
    );
    Ok(ExitCode::SUCCESS)
}
