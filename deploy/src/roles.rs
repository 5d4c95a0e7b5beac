//! Thin entry points: parse, build a runtime, call the role's library.

use crate::cli::{
    AgentArgs, Cli, Command, DynamicsArgs, GroundCommand, RtaCommand, ScenarioCommand,
};
use anyhow::Context;
use halo_dynamics::scenario::{Scenario, DEFAULT_SCENARIO_TOML};
use halo_proto::DeputyId;
use std::process::ExitCode;
use std::time::Duration;

/// Resolves on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term => {}
    }
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    // zenoh needs the multi-thread flavour.
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")
}

/// For commands that only print (no network): die quietly on a closed pipe
/// (`halo rta constraints | head`) instead of panicking in println!. Network
/// roles keep Rust's default (SIGPIPE ignored) so a dropped TCP peer is an
/// error, not a signal.
fn quiet_on_broken_pipe() {
    // SAFETY: resetting a signal disposition before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

pub fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    if matches!(cli.command, Command::Scenario(_) | Command::Rta(_)) {
        quiet_on_broken_pipe();
    }
    match cli.command {
        Command::Up(args) => runtime()?.block_on(crate::up::up(args)),
        Command::Dynamics(args) => runtime()?.block_on(dynamics(args)),
        Command::Agent(args) => runtime()?.block_on(agent(args)),
        Command::Ground(g) => match g.command {
            GroundCommand::Serve { net, out } => runtime()?.block_on(async move {
                if let Some(dir) = &out {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("cannot create {}", dir.display()))?;
                }
                let report =
                    halo_ground::station::run(&net, out.as_deref(), shutdown_signal()).await?;
                tracing::info!(
                    deputies = report.deputies.len(),
                    malformed = report.malformed_messages,
                    "ground station stopped"
                );
                Ok(ExitCode::SUCCESS)
            }),
        },
        Command::Bench(b) => runtime()?.block_on(crate::bench::bench(b)),
        Command::Rta(r) => match r.command {
            RtaCommand::Filter { set, dt } => crate::rta_cli::filter(&set, dt),
            RtaCommand::Constraints { set, json } => crate::rta_cli::help(&set, json),
        },
        Command::Scenario(s) => match s.command {
            ScenarioCommand::Default => {
                print!("{DEFAULT_SCENARIO_TOML}");
                Ok(ExitCode::SUCCESS)
            }
            ScenarioCommand::Check { file } => {
                let sc = Scenario::load(&file)?;
                print!("{}", sc.to_toml());
                eprintln!("{}: ok", file.display());
                Ok(ExitCode::SUCCESS)
            }
        },
    }
}

async fn dynamics(args: DynamicsArgs) -> anyhow::Result<ExitCode> {
    let sc = args.scenario.resolve()?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let report =
        halo_dynamics::server::run(sc, &args.net, args.out.as_deref(), shutdown_signal()).await?;
    tracing::info!(
        reason = report.end_reason.as_str(),
        sim_time_s = report.sim_time_s,
        coverage = report.coverage_fraction,
        tick_rate_hz = report.timing.tick_rate_hz,
        "dynamics server stopped"
    );
    Ok(ExitCode::SUCCESS)
}

async fn agent(args: AgentArgs) -> anyhow::Result<ExitCode> {
    let sc = args.scenario.resolve()?;
    anyhow::ensure!(args.id >= 1, "--id must be ≥ 1");
    anyhow::ensure!(
        args.plant_patience_s.is_finite() && args.plant_patience_s >= 0.0,
        "--plant-patience-s must be a number ≥ 0"
    );
    let opts = halo_agent::node::AgentOptions {
        id: DeputyId(args.id),
        controller: sc.agents.controller,
        plant_patience: Duration::from_secs_f64(args.plant_patience_s),
        out: args.out.clone(),
    };
    let s = halo_agent::node::run(opts, sc, &args.net, shutdown_signal()).await?;
    tracing::info!(
        deputy = %s.id,
        ticks = s.ticks,
        end = ?s.end.map(|e| e.reason),
        malformed = s.malformed_messages,
        late_fleet = s.late_fleet_messages,
        radio_dropped = s.radio_dropped,
        rta_interventions = s.rta.interventions,
        rta_fallbacks = s.rta.fallbacks,
        "deputy stopped"
    );
    Ok(ExitCode::SUCCESS)
}
