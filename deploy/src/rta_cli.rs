//! `halo rta …` (check the filter case by case, read its help cards) and
//! `halo bench rta`.

use anyhow::Context;
use halo_agent::rta::constraint::{Model, Peer, RtaState};
use halo_agent::rta::episode::{peers_of, run_episode, Episode, Primary};
use halo_agent::rta::Rta;
use halo_dynamics::cwh::State6;
use halo_dynamics::Scenario;
use nalgebra::{Vector3, Vector6};
use serde::Deserialize;
use serde_json::json;
use std::io::{BufRead, Write};
use std::process::ExitCode;

/// The reference prediction model (CWH, 12 kg, 1 N per axis) at step `dt`.
pub fn model(dt_s: f64) -> Model {
    let mut sc = Scenario::default();
    sc.mission.dt_s = dt_s;
    Model::from_scenario(&sc)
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
        });
    }
    Ok((
        RtaState {
            r_hill_m: Vector3::from(c.position),
            v_hill_mps: Vector3::from(c.velocity),
            sun_hill: sun.normalize(),
            peers,
            delta_v_used_mps: c.delta_v_used,
            ..Default::default()
        },
        Vector3::from(c.u_des),
    ))
}

/// Filter JSON lines from stdin, one answer line per case.
pub fn filter(set: &str, dt_s: f64) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(dt_s > 0.0 && dt_s.is_finite(), "--dt must be > 0");
    let mut rta = Rta::new(set, model(dt_s), 20.0)?;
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
                let d = rta.filter(&s, &u_des);
                json!({
                    "u_act": d.u_act,
                    "intervened": d.intervened,
                    "active": d.binding_names(),
                    "fallback": d.fallback.is_some(),
                    "fallback_reason": d.fallback,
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
pub fn help(set: &str, json_out: bool) -> anyhow::Result<ExitCode> {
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
            if *hard == halo_agent::rta::constraint::Hardness::Hard {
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

/// Tiny deterministic generator for benchmark initial states.
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn dir(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            );
            if v.norm() > 0.1 && v.norm() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

fn safe_initial(set: &str, k: usize, rng: &mut Lcg, m: &Model) -> anyhow::Result<Vec<State6>> {
    let mut probe = Rta::new(set, *m, 20.0)?;
    'draw: loop {
        let xs: Vec<State6> = (0..k)
            .map(|_| {
                let p = rng.dir() * rng.uniform(30.0, 200.0);
                let v = rng.dir() * rng.uniform(0.0, 0.2);
                Vector6::new(p[0], p[1], p[2], v[0], v[1], v[2])
            })
            .collect();
        for (i, x) in xs.iter().enumerate() {
            let peers = peers_of(&xs, i);
            let s = RtaState {
                r_hill_m: x.fixed_rows::<3>(0).into_owned(),
                v_hill_mps: x.fixed_rows::<3>(3).into_owned(),
                sun_hill: Vector3::x(),
                peers,
                delta_v_used_mps: 0.0,
                ..Default::default()
            };
            if probe.evaluate(&s).iter().any(|(_, h, _)| *h < 0.0) {
                continue 'draw;
            }
        }
        return Ok(xs);
    }
}

/// Time filter steps over closed-loop episodes with unsafe primaries.
pub fn bench(set: &str, deputies: usize, steps: u64, json_out: bool) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        (1..=32).contains(&deputies),
        "--deputies must be in [1, 32]"
    );
    anyhow::ensure!(steps >= 1000, "--steps must be ≥ 1000");
    if cfg!(debug_assertions) {
        eprintln!("warning: debug build; benchmark with `cargo run --release -- bench rta ...`");
    }
    let m = model(1.0);
    let mut rng = Lcg(7);
    let primaries = if deputies > 1 {
        [
            Primary::TowardNeighbor,
            Primary::BangBang,
            Primary::TowardChief,
        ]
    } else {
        [Primary::TowardChief, Primary::BangBang, Primary::Outward]
    };
    let mut times = Vec::with_capacity(steps as usize + 20_000);
    let mut paths = [0u64; 4];
    let mut max_by_path = [0.0f64; 4];
    let mut episode = 0usize;
    while (times.len() as u64) < steps {
        let e = Episode {
            set: set.to_string(),
            initial: safe_initial(set, deputies, &mut rng, &m)?,
            primary: primaries[episode % 3],
            ticks: 2_000,
            seed: episode as u64 + 1,
            sun_theta0_rad: rng.uniform(0.0, std::f64::consts::TAU),
            model: m,
            fuel_budget_mps: 20.0,
        };
        let r = run_episode(&e, true)?;
        anyhow::ensure!(
            r.hard_violations == 0,
            "episode {episode}: a hard constraint was violated"
        );
        times.extend(r.times_us);
        for (a, b) in paths.iter_mut().zip(r.paths) {
            *a += b;
        }
        for (a, b) in max_by_path.iter_mut().zip(r.max_us_by_path) {
            *a = a.max(b);
        }
        episode += 1;
    }
    // Thrust-channel barrier rows of one deputy with deputies − 1 neighbours.
    let mut probe = Rta::new(set, m, 20.0)?;
    let sample = safe_initial(set, deputies, &mut Lcg(11), &m)?;
    let peers = peers_of(&sample, 0);
    let s0 = RtaState {
        r_hill_m: sample[0].fixed_rows::<3>(0).into_owned(),
        v_hill_mps: sample[0].fixed_rows::<3>(3).into_owned(),
        sun_hill: Vector3::x(),
        peers,
        ..Default::default()
    };
    let barrier_rows = probe.evaluate(&s0).len();
    times.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
    let value = json!({
        "set": set,
        "constraints": barrier_rows,
        "deputies": deputies,
        "steps": times.len(),
        "episodes": episode,
        "median_us": q(0.5),
        "p99_us": q(0.99),
        "max_us": times[times.len() - 1],
        "paths": { "pass": paths[0], "exact": paths[1], "clarabel": paths[2], "backup": paths[3] },
        "max_us_by_path": { "pass": max_by_path[0], "exact": max_by_path[1], "clarabel": max_by_path[2], "backup": max_by_path[3] },
        "release_build": !cfg!(debug_assertions),
    });
    if json_out {
        println!("{value}");
    } else {
        println!("{}", serde_json::to_string_pretty(&value)?);
    }
    Ok(ExitCode::SUCCESS)
}
