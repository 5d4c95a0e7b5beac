//! `halo rta …` (check the filter case by case, read its help cards) and
//! `halo bench rta`.

use anyhow::Context;
use halo_physics::cwh::State6;
use halo_rta::episode::{
    peers_of, run_attitude_episode, run_episode, AttitudeEpisode, AttitudePrimary, Episode,
    Primary, StepTimes,
};
use halo_rta::Rta;
use halo_rta::{Model, Peer, RtaState};
use halo_world::Scenario;
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use serde::Deserialize;
use serde_json::json;
use std::f64::consts::PI;
use std::io::{BufRead, Write};
use std::process::ExitCode;

/// The reference prediction model (CWH, 12 kg, 1 N per axis) at step `dt`.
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
pub fn filter(set: &str, dt_s: f64, guard: bool) -> anyhow::Result<ExitCode> {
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
            if *hard == halo_rta::Hardness::Hard {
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

/// Timings of one channel over the benchmark workload, repeated.
#[derive(Default)]
struct ChannelTimes {
    /// Per repeat, the step times in workload order, µs.
    runs: Vec<Vec<f64>>,
    paths: [u64; 4],
    max_by_path: [f64; 4],
    clarabel_solves: u64,
    guarded: u64,
    episodes: u64,
}

impl ChannelTimes {
    /// Add one episode of repeat `run`; returns how many steps it timed.
    fn add(&mut self, run: usize, t: StepTimes) -> u64 {
        if self.runs.len() <= run {
            self.runs.push(Vec::new());
        }
        let timed = t.times_us.len() as u64;
        self.runs[run].extend(t.times_us);
        if run == 0 {
            for (a, b) in self.paths.iter_mut().zip(t.paths) {
                *a += b;
            }
            self.clarabel_solves += t.clarabel_solves;
            self.guarded += t.guarded;
            self.episodes += 1;
        }
        for (a, b) in self.max_by_path.iter_mut().zip(t.max_us_by_path) {
            *a = a.max(b);
        }
        timed
    }

    /// Median, p99 and maximum over every timed step of every repeat, and
    /// the maximum over steps of each step's fastest repeat (the workload is
    /// deterministic, so repeats time identical computations; a step slow in
    /// every repeat is slow because of its work, not because the VM was
    /// interrupted).
    fn summary(&self) -> serde_json::Value {
        let mut all: Vec<f64> = self.runs.iter().flatten().copied().collect();
        all.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| all[((all.len() - 1) as f64 * p).round() as usize];
        let n = self.runs.iter().map(Vec::len).min().unwrap_or(0);
        let max_of_min = (0..n)
            .map(|i| self.runs.iter().map(|r| r[i]).fold(f64::INFINITY, f64::min))
            .fold(0.0, f64::max);
        json!({
            "steps": n,
            "episodes": self.episodes,
            "repeats": self.runs.len(),
            "median_us": q(0.5),
            "p99_us": q(0.99),
            "max_us": all[all.len() - 1],
            "max_us_fastest_repeat": max_of_min,
            "paths": { "pass": self.paths[0], "exact": self.paths[1], "slack": self.paths[2], "backup": self.paths[3] },
            "max_us_by_path": { "pass": self.max_by_path[0], "exact": self.max_by_path[1], "slack": self.max_by_path[2], "backup": self.max_by_path[3] },
            "clarabel_solves": self.clarabel_solves,
            "sampled_data_guard_steps": self.guarded,
        })
    }
}

pub fn bench(
    set: &str,
    deputies: usize,
    steps: u64,
    repeats: usize,
    json_out: bool,
) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        (1..=32).contains(&deputies),
        "--deputies must be in [1, 32]"
    );
    anyhow::ensure!(steps >= 1000, "--steps must be ≥ 1000");
    anyhow::ensure!((1..=20).contains(&repeats), "--repeats must be in [1, 20]");
    if cfg!(debug_assertions) {
        eprintln!("warning: debug build; benchmark with `cargo run --release -- bench rta ...`");
    }
    let m = model(1.0);
    let primaries = if deputies > 1 {
        [
            Primary::TowardNeighbor,
            Primary::BangBang,
            Primary::TowardChief,
        ]
    } else {
        [Primary::TowardChief, Primary::BangBang, Primary::Outward]
    };
    let mut probe = Rta::new(set, m, 20.0)?;
    let mut thrust = ChannelTimes::default();
    let mut torque = ChannelTimes::default();
    for run in 0..repeats {
        // Thrust channel: translational episodes with unsafe primaries.
        let mut rng = Lcg(7);
        let mut episode = 0usize;
        let mut timed = 0u64;
        while timed < steps {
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
            timed += thrust.add(run, r.timing);
            episode += 1;
        }
        // Torque channel: attitude episodes (slew into the sun, spin up) on
        // the true rigid body, as many steps as the thrust channel.
        if !probe.has_torque_constraints() {
            continue;
        }
        let mut rng = Lcg(13);
        let mut k = 0u64;
        let mut timed = 0u64;
        while timed < steps {
            let e = AttitudeEpisode {
                set: set.to_string(),
                q_body_to_hill0: UnitQuaternion::from_euler_angles(
                    rng.uniform(-PI, PI),
                    rng.uniform(-PI / 2.0, PI / 2.0),
                    rng.uniform(-PI, PI),
                ),
                w_rel0_radps: Vector3::new(
                    rng.uniform(-0.01, 0.01),
                    rng.uniform(-0.01, 0.01),
                    rng.uniform(-0.01, 0.01),
                ),
                sun_theta0_rad: rng.uniform(0.0, std::f64::consts::TAU),
                primary: if k.is_multiple_of(2) {
                    AttitudePrimary::SlewIntoSun
                } else {
                    AttitudePrimary::SpinUp
                },
                ticks: 2_000,
                model: m,
            };
            timed += torque.add(run, run_attitude_episode(&e, true)?.timing);
            k += 1;
        }
    }
    // Thrust-channel barrier rows of one deputy with deputies − 1 neighbours.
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
    let mut value = thrust.summary();
    value["set"] = json!(set);
    value["constraints"] = json!(barrier_rows);
    value["deputies"] = json!(deputies);
    value["torque"] = if torque.runs.is_empty() {
        serde_json::Value::Null
    } else {
        torque.summary()
    };
    value["release_build"] = json!(!cfg!(debug_assertions));
    if json_out {
        println!("{value}");
    } else {
        println!("{}", serde_json::to_string_pretty(&value)?);
    }
    Ok(ExitCode::SUCCESS)
}
