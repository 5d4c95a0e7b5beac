//! The operator's console behind `halo ground`: send a command to one
//! deputy and print its outcome, ask the station a question and print its
//! answer, list what a deputy can fly. Human tables by default, one JSON
//! object with `--json`; exit status 0 done, 1 refused by the deputy, 2 no
//! answer or bad input.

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

/// Which running mission an operator command is for.
#[derive(Debug, Clone, Args)]
pub struct Target {
    /// The mission's run folder (`halo up --out DIR`; by default
    /// runs/<time>): its processes.json names the mission and the radio,
    /// and its auth/radio-operator is the login used (unless --radio-login
    /// is given, e.g. DIR/auth/radio-observer for read-only questions).
    /// Default: the newest mission still running under runs/, unless
    /// --mission is given (then --radio, or its default, is used).
    #[arg(long, value_name = "DIR", global = true)]
    pub run: Option<PathBuf>,
    #[command(flatten)]
    pub net: NetArgs,
}

impl Target {
    /// Was a mission named (`--mission` or `HALO_MISSION`) rather than left to be found?
    pub fn names_a_mission(&self) -> bool {
        self.net.mission != "default" || std::env::var_os("HALO_MISSION").is_some()
    }

    /// The mission and endpoints to talk to.
    pub fn resolve(&self) -> anyhow::Result<NetArgs> {
        let run = match &self.run {
            Some(r) => r.clone(),
            None if self.names_a_mission() => return Ok(self.net.clone()),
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
        // The run's operator login, unless one was given.
        if net.radio_login.is_none() {
            net.radio_login = v["auth"]
                .as_str()
                .map(|d| PathBuf::from(d).join("radio-operator"));
        }
        Ok(net)
    }
}

/// A command to one deputy: which, how long to wait, how to print.
#[derive(Debug, Clone, Args)]
pub struct ToDeputy {
    #[command(flatten)]
    pub target: Target,
    /// Deputy to command (required).
    #[arg(long, global = true)]
    pub deputy: Option<u32>,
    /// How long to wait for the deputy's answer, ms.
    #[arg(long, global = true, default_value_t = 5000, value_parser = clap::value_parser!(u32).range(1..=60_000))]
    pub timeout_ms: u32,
    /// Print the outcome as one JSON object.
    #[arg(long, global = true)]
    pub json: bool,
}

#[derive(Debug, Clone, Subcommand)]
pub enum RtaAction {
    /// Print the deputy's RTA configuration: constraints in priority order, on/off, parameters.
    Show,
    /// One constraint's help card: what it protects, how, its parameters with units, ranges and current values.
    Explain { constraint: String },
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

/// A question to the station: which mission, how long to wait, how to print.
#[derive(Debug, Clone, Args)]
pub struct Ask {
    #[command(flatten)]
    pub target: Target,
    /// Print the answer as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// How long to wait for the station, ms.
    #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u32).range(1..=60_000))]
    pub timeout_ms: u32,
}

/// Bad input or no mission: the reason, exit status 2.
pub fn refuse(e: anyhow::Error) -> anyhow::Result<ExitCode> {
    eprintln!("error: {e:#}");
    Ok(ExitCode::from(2))
}

/// Ask the station a question and print its answer.
pub fn question(ask: &Ask, q: StationQuery) -> anyhow::Result<ExitCode> {
    let (json, timeout_ms) = (ask.json, ask.timeout_ms);
    let net = match ask.target.resolve() {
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

/// The exit status of an outcome.
fn status(o: &Outcome) -> ExitCode {
    match o {
        Outcome::Applied(_) => ExitCode::SUCCESS,
        Outcome::Refused(_) => ExitCode::from(1),
        Outcome::NoAnswer(_) => ExitCode::from(2),
    }
}

/// Send `body` to the deputy of `to` and wait for its outcome.
fn outcome(
    to: &ToDeputy,
    body: CommandBody,
) -> anyhow::Result<Result<halo_proto::command::CommandOutcome, ExitCode>> {
    let Some(deputy) = to.deputy else {
        eprintln!("error: say which deputy: --deputy N (ids start at 1)");
        return Ok(Err(ExitCode::from(2)));
    };
    let net = match to.target.resolve() {
        Ok(n) => n,
        Err(e) => return refuse(e).map(Err),
    };
    let sent = super::runtime()?.block_on(halo_ground::operator::send(
        &net,
        DeputyId(deputy),
        body,
        Duration::from_millis(to.timeout_ms as u64),
    ));
    match sent {
        Ok(o) => Ok(Ok(o)),
        Err(e) => refuse(e.into()).map(Err),
    }
}

/// Send one command and print its outcome.
pub fn send(to: ToDeputy, body: CommandBody) -> anyhow::Result<ExitCode> {
    let o = match outcome(&to, body)? {
        Ok(o) => o,
        Err(code) => return Ok(code),
    };
    if to.json {
        println!("{}", views::outcome_json(&o));
    } else {
        println!("{}", views::outcome_line(&o));
    }
    Ok(status(&o.outcome))
}

/// `halo ground rta …`.
pub fn rta(to: ToDeputy, action: RtaAction) -> anyhow::Result<ExitCode> {
    let body = match &action {
        RtaAction::Show | RtaAction::Explain { .. } => CommandBody::RtaShow,
        RtaAction::Enable { constraint } => CommandBody::RtaSetEnabled {
            constraint: constraint.clone(),
            enabled: true,
        },
        RtaAction::Disable { constraint } => CommandBody::RtaSetEnabled {
            constraint: constraint.clone(),
            enabled: false,
        },
        RtaAction::Set {
            constraint,
            param,
            value,
        } => {
            if !value.is_finite() {
                return refuse(anyhow::anyhow!("the value must be a finite number"));
            }
            CommandBody::RtaSetParam {
                constraint: constraint.clone(),
                param: param.clone(),
                value: *value,
            }
        }
        RtaAction::Priority { order } => CommandBody::RtaSetPriority {
            order: order.clone(),
        },
    };
    let o = match outcome(&to, body)? {
        Ok(o) => o,
        Err(code) => return Ok(code),
    };
    let report = match &o.outcome {
        Outcome::Applied(Some(Answer::RtaConfig(r))) => Some(r),
        _ => None,
    };
    match (&action, report) {
        (RtaAction::Explain { constraint }, Some(r)) => {
            let Some(c) = r.constraints.iter().find(|c| &c.name == constraint) else {
                let known: Vec<&str> = r.constraints.iter().map(|c| c.name.as_str()).collect();
                eprintln!(
                    "error: deputy {} flies no constraint `{constraint}`; it has: {}",
                    o.deputy,
                    known.join(", ")
                );
                return Ok(ExitCode::from(1));
            };
            if to.json {
                println!("{}", serde_json::to_value(c)?);
            } else {
                print!("{}", views::constraint_card(o.deputy.0, c));
            }
        }
        (RtaAction::Show, Some(r)) if !to.json => print!("{}", views::rta_table(o.deputy.0, r)),
        _ if to.json => println!("{}", views::outcome_json(&o)),
        _ => println!("{}", views::outcome_line(&o)),
    }
    Ok(status(&o.outcome))
}

/// `halo ground policy list`: what this installation can fly.
pub fn policy_list(json: bool) -> anyhow::Result<ExitCode> {
    let sets: Vec<serde_json::Value> = halo_flight::policy::list()
        .into_iter()
        .map(|(dir, m)| match m {
            Ok(m) => serde_json::json!({ "name": m.name, "kind": "policy set", "task": m.task,
                "description": m.description, "dir": dir }),
            Err(e) => serde_json::json!({ "name": dir.file_name().map(|n| n.to_string_lossy().to_string()),
                "kind": "unreadable", "error": e.to_string(), "dir": dir }),
        })
        .collect();
    let classical: Vec<serde_json::Value> = halo_proto::ControllerKind::ALL
        .iter()
        .filter(|k| **k != halo_proto::ControllerKind::Nncs)
        .map(|k| serde_json::json!({ "name": k.to_string(), "kind": "controller", "description": k.help() }))
        .collect();
    if json {
        println!(
            "{}",
            serde_json::json!({ "policy_sets": sets, "controllers": classical })
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!("{:<22} {:<12} description", "name", "kind");
    for v in sets.iter().chain(&classical) {
        println!(
            "{:<22} {:<12} {}",
            v["name"].as_str().unwrap_or("?"),
            v["kind"].as_str().unwrap_or("?"),
            v["description"]
                .as_str()
                .or(v["error"].as_str())
                .unwrap_or("")
        );
    }
    println!(
        "\n(`halo ground policy set --deputy N NAME`; the deputy checks the set on its own host)"
    );
    Ok(ExitCode::SUCCESS)
}
