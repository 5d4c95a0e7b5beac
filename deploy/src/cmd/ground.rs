//! `halo ground`: the ground station (`serve`) and the operator's commands
//! to a running one (`rta`).

use anyhow::Context;
use clap::{Args, Subcommand};
use halo_ground::views;
use halo_link::NetArgs;
use halo_proto::command::{Answer, CommandBody, Outcome};
use halo_proto::DeputyId;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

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
        /// The mission's scenario file: the station takes its `[links]`
        /// settings (heartbeat period, degraded and lost thresholds).
        /// Default: the built-in scenario's.
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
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

pub fn run(args: GroundArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        GroundCommand::Serve { net, out, scenario } => {
            if let Some(dir) = &out {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            let links = halo_world::scenario::Scenario::load_with(scenario.as_deref(), &[])?.links;
            let report = super::runtime()?.block_on(halo_ground::station::run(
                &net,
                out.as_deref(),
                links,
                halo_link::shutdown_signal(),
            ))?;
            tracing::info!(
                deputies = report.deputies.len(),
                malformed = report.malformed_messages,
                "ground station stopped"
            );
            Ok(ExitCode::SUCCESS)
        }
        GroundCommand::Rta {
            net,
            deputy,
            timeout_ms,
            json,
            action,
        } => operator_rta(net, deputy, timeout_ms, json, action),
    }
}

/// `halo ground rta`: one RTA command to one deputy through the ground station.
fn operator_rta(
    net: NetArgs,
    deputy: Option<u32>,
    timeout_ms: u32,
    json: bool,
    action: RtaAction,
) -> anyhow::Result<ExitCode> {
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
    let sent = super::runtime()?.block_on(halo_ground::operator::send(
        &net,
        DeputyId(deputy),
        body,
        Duration::from_millis(timeout_ms as u64),
    ));
    let outcome = match sent {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    if json {
        println!("{}", views::outcome_json(&outcome));
    } else if let Outcome::Applied(Some(Answer::RtaConfig(r))) = &outcome.outcome {
        print!("{}", views::rta_table(deputy, r));
    } else {
        println!("{}", views::outcome_line(&outcome));
    }
    Ok(match outcome.outcome {
        Outcome::Applied(_) => ExitCode::SUCCESS,
        Outcome::Refused(_) => ExitCode::from(1),
        Outcome::NoAnswer(_) => ExitCode::from(2),
    })
}
