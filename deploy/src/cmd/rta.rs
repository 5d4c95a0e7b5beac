//! `halo rta`: check the filter case by case (JSON lines in, one answer
//! per line out) and print the constraints' help cards.

use anyhow::Context;
use clap::{Args, Subcommand};
use halo_rta::{Hardness, Model, Peer, Rta, RtaState};
use halo_world::Scenario;
use nalgebra::Vector3;
use serde::Deserialize;
use serde_json::json;
use std::io::{BufRead, Write};
use std::process::ExitCode;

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
    /// Each line is answered by a fresh filter (no fuel latch or switching state carried over), unless --stateful.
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
        /// Carry the filter's state (fuel latch, switching constraints'
        /// backup flags) from each line to the next, as one deputy's
        /// filter does over a mission. Default: every line is answered by
        /// a fresh filter, so an answer never depends on the lines before it.
        #[arg(long)]
        stateful: bool,
    },
    /// Print the help card of every constraint in a set: what it keeps, how, and its parameters with units and ranges.
    Constraints {
        #[arg(long, default_value = "multi")]
        set: String,
        #[arg(long)]
        json: bool,
        /// Print the commented `[rta.params]` block of the default scenario
        /// file instead (every parameter, default, unit and range).
        #[arg(long, conflicts_with = "json")]
        toml: bool,
    },
}

pub fn run(args: RtaArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        RtaCommand::Filter {
            set,
            dt,
            no_guard,
            stateful,
        } => filter(&set, dt, !no_guard, stateful),
        RtaCommand::Constraints { toml: true, .. } => {
            print!(
                "{}",
                halo_flight::safety::params_toml(&Scenario::default())?
            );
            Ok(ExitCode::SUCCESS)
        }
        RtaCommand::Constraints { set, json, .. } => help(&set, json),
    }
}

/// The reference prediction model (the default scenario's deputy and
/// envelope) at step `dt`.
pub fn model(dt_s: f64) -> Model {
    let mut sc = Scenario::default();
    sc.mission.dt_s = dt_s;
    halo_flight::safety::rta_model(&sc)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Other {
    position: [f64; 3],
    velocity: [f64; 3],
    /// Known to cooperate (runs its own RTA and is heard on the radio).
    #[serde(default)]
    cooperative: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    position: [f64; 3],
    velocity: [f64; 3],
    sun: [f64; 3],
    u_des: [f64; 3],
    #[serde(default)]
    others: Vec<Other>,
    #[serde(default)]
    delta_v_used: f64,
}

fn finite(name: &str, a: &[f64]) -> Result<(), String> {
    if a.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(format!("`{name}` must be finite numbers"))
    }
}

fn state_of(c: &Case) -> Result<(RtaState, Vector3<f64>), String> {
    finite("position", &c.position)?;
    finite("velocity", &c.velocity)?;
    finite("sun", &c.sun)?;
    finite("u_des", &c.u_des)?;
    finite("delta_v_used", &[c.delta_v_used])?;
    let sun = Vector3::from(c.sun);
    if (sun.norm() - 1.0).abs() > 1e-3 {
        return Err(format!(
            "`sun` must be a unit vector (its norm is {:.6})",
            sun.norm()
        ));
    }
    let mut peers = Vec::new();
    for (i, o) in c.others.iter().enumerate() {
        finite("others.position", &o.position)?;
        finite("others.velocity", &o.velocity)?;
        peers.push(Peer {
            id: i as u32 + 1,
            r_hill_m: Vector3::from(o.position),
            v_hill_mps: Vector3::from(o.velocity),
            cooperative: o.cooperative,
            sigma_r_m: 0.0,
            sigma_v_mps: 0.0,
        });
    }
    Ok((
        RtaState::at(
            Vector3::from(c.position),
            Vector3::from(c.velocity),
            sun.normalize(),
        )
        .with_peers(peers)
        .with_delta_v_used(c.delta_v_used),
        Vector3::from(c.u_des),
    ))
}

/// Filter JSON lines from stdin, one answer line per case.
fn filter(set: &str, dt_s: f64, guard: bool, stateful: bool) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(dt_s > 0.0 && dt_s.is_finite(), "--dt must be > 0");
    let mut rta = Rta::new(set, model(dt_s), 20.0)?;
    rta.set_sampled_data_guard(guard);
    let stdin = std::io::stdin();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut errors = 0u64;
    for (n, line) in stdin.lock().lines().enumerate() {
        let line = line.context("cannot read stdin")?;
        if line.trim().is_empty() {
            continue;
        }
        let answer = match serde_json::from_str::<Case>(&line)
            .map_err(|e| e.to_string())
            .and_then(|c| state_of(&c))
        {
            Ok((s, u_des)) => {
                if !stateful {
                    // What a fresh filter would answer: the latch and the
                    // switching flags are the only state a filter carries.
                    rta.new_episode();
                }
                let d = rta.filter(&s, &u_des);
                json!({
                    "u_act": d.u_act,
                    "intervened": d.intervened,
                    "active": d.binding_names(),
                    "fallback": d.fallback.is_some(),
                    "fallback_reason": d.fallback,
                    "guard_blend": d.guard_blend,
                    "solver": d.path,
                    "min_h": d.min_h,
                    "min_h_constraint": d.min_h_name,
                    "solve_time_us": d.solve_time_us,
                })
            }
            Err(e) => {
                errors += 1;
                json!({ "error": format!("line {}: {e}", n + 1) })
            }
        };
        writeln!(out, "{answer}")?;
    }
    out.flush()?;
    if errors > 0 {
        eprintln!("{errors} malformed line(s) answered with an error line");
    }
    Ok(ExitCode::SUCCESS)
}

/// Print the help cards of a set.
fn help(set: &str, json_out: bool) -> anyhow::Result<ExitCode> {
    let rta = Rta::new(set, model(1.0), 20.0)?;
    let cards = rta.help();
    if json_out {
        let v: Vec<_> = cards.iter().enumerate().map(|(i, (name, hard, text, params))| json!({ "rank": i + 1, "name": name, "hardness": hard, "help": text, "params": params })).collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({ "set": set, "constraints": v }))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!("constraint set `{set}` (priority order: rank 1 is relaxed last; hard constraints are never relaxed)\n");
    for (i, (name, hard, text, params)) in cards.iter().enumerate() {
        println!(
            "{}. {name} ({})",
            i + 1,
            if *hard == Hardness::Hard {
                "hard"
            } else {
                "soft"
            }
        );
        println!("   {text}");
        for p in params.iter() {
            println!(
                "   - {} = {} {} (range {} … {}; default {}): {}",
                p.name, p.value, p.unit, p.min, p.max, p.default, p.doc
            );
        }
        println!();
    }
    Ok(ExitCode::SUCCESS)
}
