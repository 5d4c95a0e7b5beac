//! `halo ground`: the ground station (`serve`) and the operator's console
//! to a running one: `status`, `timeline`, `history` (questions the
//! station answers from what it knows) and `rta` (commands to a deputy).

use anyhow::Context;
use clap::{Args, Subcommand};
use halo_ground::views;
use halo_link::NetArgs;
use halo_proto::command::{Answer, CommandBody, Outcome};
use halo_proto::operator::{StationAnswer, StationQuery};
use halo_proto::DeputyId;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Debug, Args)]
pub struct GroundArgs {
    #[command(subcommand)]
    pub command: GroundCommand,
}

/// Which running mission an operator command is for.
#[derive(Debug, Clone, Args)]
pub struct Target {
    /// The mission's run folder (`halo up --out DIR`; by default
    /// runs/<time>): its processes.json names the mission and the radio.
    /// Default: the newest mission still running under runs/, unless
    /// --mission is given (then --radio, or its default, is used).
    #[arg(long, value_name = "DIR")]
    pub run: Option<PathBuf>,
    #[command(flatten)]
    pub net: NetArgs,
}

impl Target {
    /// The mission and endpoints to talk to.
    pub fn resolve(&self) -> anyhow::Result<NetArgs> {
        let explicit = self.net.mission != "default" || std::env::var_os("HALO_MISSION").is_some();
        let run = match &self.run {
            Some(r) => r.clone(),
            None if explicit => return Ok(self.net.clone()),
            None => super::newest_live_run()?,
        };
        let path = run.join("processes.json");
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "{} has no processes.json: not a `halo up` run folder (or it has not started yet)",
                run.display()
            )
        })?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not JSON", path.display()))?;
        let field = |k: &str| {
            v[k].as_str()
                .map(str::to_string)
                .with_context(|| format!("{} has no `{k}`", path.display()))
        };
        if !run.join("control.sock").exists() {
            anyhow::bail!(
                "the mission in {} is not running (its launcher has exited; its records are in that folder)",
                run.display()
            );
        }
        let mut net = self.net.clone();
        net.mission = field("mission")?;
        net.radio = field("radio")?;
        net.plant = field("plant")?;
        Ok(net)
    }
}

#[derive(Debug, Subcommand)]
pub enum GroundCommand {
    /// The fleet at a glance: one row per deputy (mode, policy, range and
    /// speed, Δv used and budget, points and fleet coverage, RTA
    /// interventions in the last minute and in all with the binding
    /// constraints, link states).
    #[command(
        after_help = "Examples:\n  halo ground status                    the newest running mission under runs/\n  \
        halo ground status --run runs/20261218T101500Z-4242 --json\n  \
        halo ground status --mission M --radio tcp/127.0.0.1:PORT\n\n\
        Exit status: 0 answered, 2 no station answered (the mission is not running?) or bad input."
    )]
    Status {
        #[command(flatten)]
        target: Target,
        /// Print the answer as one JSON object.
        #[arg(long)]
        json: bool,
        /// How long to wait for the station, ms.
        #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u32).range(1..=60_000))]
        timeout_ms: u32,
    },
    /// When and why the RTA intervened: time, deputy, the binding
    /// constraints with their barrier value h, the size of the correction,
    /// the fallback.
    #[command(
        after_help = "Examples:\n  halo ground timeline\n  halo ground timeline --deputy 2 --since 1200\n  \
        halo ground timeline --json"
    )]
    Timeline {
        #[command(flatten)]
        target: Target,
        /// Only this deputy.
        #[arg(long)]
        deputy: Option<u32>,
        /// Only entries at or after this mission time, s.
        #[arg(long, value_name = "T")]
        since: Option<f64>,
        #[arg(long)]
        json: bool,
        #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u32).range(1..=60_000))]
        timeout_ms: u32,
    },
    /// Every command the station sent: operator, sequence number, time,
    /// outcome and reason, sends (1 + resends).
    #[command(after_help = "Examples:\n  halo ground history\n  halo ground history --json")]
    History {
        #[command(flatten)]
        target: Target,
        #[arg(long)]
        json: bool,
        #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u32).range(1..=60_000))]
        timeout_ms: u32,
    },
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
        after_help = "Examples (the newest running mission under runs/; or --run DIR; or --mission M --radio R):\n  \
        halo ground rta --deputy 2 show\n  \
        halo ground rta --run runs/20261218T101500Z-4242 --deputy 2 set speed_limit v0_mps 0.3\n  \
        halo ground rta ... --deputy 2 disable sun_keep_out\n  \
        halo ground rta ... --deputy 2 priority passively_safe keep_in_zone ...\n\n\
        Exit status: 0 applied, 1 refused by the deputy (the reason is printed; nothing changed), \
        2 no answer or bad input.\n\
        `halo rta constraints` lists every constraint and parameter with units and ranges."
    )]
    Rta {
        #[command(flatten)]
        target: Target,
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
            target,
            deputy,
            timeout_ms,
            json,
            action,
        } => match target.resolve() {
            Ok(net) => operator_rta(net, deputy, timeout_ms, json, action),
            Err(e) => refuse(e),
        },
        GroundCommand::Status {
            target,
            json,
            timeout_ms,
        } => question(&target, StationQuery::Status, json, timeout_ms),
        GroundCommand::Timeline {
            target,
            deputy,
            since,
            json,
            timeout_ms,
        } => {
            if since.is_some_and(|s| !s.is_finite()) {
                return refuse(anyhow::anyhow!("--since must be a finite mission time, s"));
            }
            let q = StationQuery::Timeline {
                deputy: deputy.map(DeputyId),
                since_t_s: since,
            };
            question(&target, q, json, timeout_ms)
        }
        GroundCommand::History {
            target,
            json,
            timeout_ms,
        } => question(&target, StationQuery::History, json, timeout_ms),
    }
}

/// Bad input or no mission: the reason, exit status 2.
fn refuse(e: anyhow::Error) -> anyhow::Result<ExitCode> {
    eprintln!("error: {e:#}");
    Ok(ExitCode::from(2))
}

/// Ask the station a question and print its answer.
fn question(
    target: &Target,
    q: StationQuery,
    json: bool,
    timeout_ms: u32,
) -> anyhow::Result<ExitCode> {
    let net = match target.resolve() {
        Ok(n) => n,
        Err(e) => return refuse(e),
    };
    let answer = super::runtime()?.block_on(halo_ground::operator::ask(
        &net,
        q,
        Duration::from_millis(timeout_ms as u64),
    ));
    let answer = match answer {
        Ok(a) => a,
        Err(e) => return refuse(e.into()),
    };
    if json {
        let v = match &answer {
            StationAnswer::Status(s) => serde_json::to_value(s)?,
            StationAnswer::Timeline { rows, left_off } => {
                serde_json::json!({ "rows": rows, "left_off": left_off })
            }
            StationAnswer::History { rows, left_off } => {
                serde_json::json!({ "rows": rows, "left_off": left_off })
            }
        };
        println!("{v}");
    } else {
        match &answer {
            StationAnswer::Status(s) => print!("{}", views::status_table(s)),
            StationAnswer::Timeline { rows, left_off } => {
                print!("{}", views::timeline_table(rows, *left_off))
            }
            StationAnswer::History { rows, left_off } => {
                print!("{}", views::history_table(rows, *left_off))
            }
        }
    }
    Ok(ExitCode::SUCCESS)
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
