//! Thin entry points: parse, build a runtime, call the role's library.

use crate::cli::{
    AgentArgs, Cli, Command, DynamicsArgs, GroundCommand, RtaAction, RtaCommand, ScenarioCommand,
};
use anyhow::Context;
use halo_proto::DeputyId;
use halo_world::scenario::{Scenario, DEFAULT_SCENARIO_TOML};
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
            GroundCommand::Rta {
                net,
                deputy,
                timeout_ms,
                json,
                action,
            } => runtime()?.block_on(operator_rta(net, deputy, timeout_ms, json, action)),
        },
        Command::Bench(b) => runtime()?.block_on(crate::bench::bench(b)),
        Command::Train(a) => crate::learn_cli::train_cmd(a),
        Command::Eval(a) => crate::learn_cli::eval_cmd(a),
        Command::Policies { json } => crate::learn_cli::policies_cmd(json),
        Command::Rta(r) => match r.command {
            RtaCommand::Filter { set, dt, no_guard } => crate::rta_cli::filter(&set, dt, !no_guard),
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

/// `halo ground rta`: one RTA command to one deputy through the ground station.
async fn operator_rta(
    net: halo_link::NetArgs,
    deputy: Option<u32>,
    timeout_ms: u32,
    json: bool,
    action: RtaAction,
) -> anyhow::Result<ExitCode> {
    use halo_proto::command::CommandBody;
    let Some(deputy) = deputy else {
        eprintln!("error: say which deputy: --deputy N (ids start at 1)");
        return Ok(ExitCode::from(2));
    };
    let body = match action {
        RtaAction::Show => CommandBody::RtaShow,
        RtaAction::Enable { constraint } => CommandBody::RtaSetEnabled {
            constraint,
            enabled: true,
        },
        RtaAction::Disable { constraint } => CommandBody::RtaSetEnabled {
            constraint,
            enabled: false,
        },
        RtaAction::Set {
            constraint,
            param,
            value,
        } => {
            anyhow::ensure!(value.is_finite(), "the value must be a finite number");
            CommandBody::RtaSetParam {
                constraint,
                param,
                value,
            }
        }
        RtaAction::Priority { order } => CommandBody::RtaSetPriority { order },
    };
    let show = matches!(body, CommandBody::RtaShow);
    let outcome = match halo_ground::operator::send(
        &net,
        halo_proto::DeputyId(deputy),
        body,
        std::time::Duration::from_millis(timeout_ms as u64),
    )
    .await
    {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let detail: Option<serde_json::Value> = outcome
        .detail
        .as_deref()
        .and_then(|d| serde_json::from_str(d).ok());
    if json {
        println!(
            "{}",
            serde_json::json!({
                "deputy": deputy,
                "seq": outcome.seq,
                "answered": outcome.answered,
                "applied": outcome.applied,
                "reason": outcome.reason,
                "detail": detail,
            })
        );
    } else if outcome.applied {
        match (&detail, show) {
            (Some(d), true) => print!("{}", render_config(deputy, d)),
            _ => println!("deputy {deputy}: applied (seq {})", outcome.seq),
        }
    } else {
        println!(
            "deputy {deputy}: {}: {}",
            if outcome.answered {
                "refused"
            } else {
                "not applied"
            },
            outcome.reason.as_deref().unwrap_or("no reason given")
        );
    }
    Ok(if outcome.applied {
        ExitCode::SUCCESS
    } else if outcome.answered {
        ExitCode::from(1)
    } else {
        ExitCode::from(2)
    })
}

/// The RTA configuration as a table for the operator.
fn render_config(deputy: u32, d: &serde_json::Value) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "deputy {deputy}: constraint set `{}`",
        d["set"].as_str().unwrap_or("?")
    );
    let _ = writeln!(
        s,
        "{:<4} {:<24} {:<5} {:<4} parameters",
        "rank", "constraint", "kind", "on"
    );
    for c in d["constraints"].as_array().into_iter().flatten() {
        let rank = c["rank"]
            .as_u64()
            .map(|r| r.to_string())
            .unwrap_or_else(|| "-".into());
        let kind = if c["hard"].as_bool() == Some(true) {
            "hard"
        } else {
            "soft"
        };
        let on = if c["enabled"].as_bool() == Some(true) {
            "yes"
        } else {
            "no"
        };
        let params: Vec<String> = c["params"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| {
                format!(
                    "{}={}{}",
                    p["name"].as_str().unwrap_or("?"),
                    p["value"],
                    match p["unit"].as_str() {
                        Some("") | None => String::new(),
                        Some(u) => format!(" {u}"),
                    }
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "{rank:<4} {:<24} {kind:<5} {on:<4} {}",
            c["name"].as_str().unwrap_or("?"),
            params.join(", ")
        );
    }
    let f = &d["fuel_limit"];
    if f["enabled"].as_bool() == Some(true) {
        let _ = writeln!(
            s,
            "fuel limit: {} m/s budget{}",
            f["budget_mps"],
            if f["latched"].as_bool() == Some(true) {
                " (latched: parked on a natural-motion trajectory)"
            } else {
                ""
            }
        );
    }
    s
}
