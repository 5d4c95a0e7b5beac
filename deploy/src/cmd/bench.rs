//! `halo bench`: measurements that print one JSON object on stdout (see
//! BENCHMARKS.md for what each measures and the figures).

use super::emit;
use crate::args::tumble_modes;
use crate::launch::{launch_mission, Launch};
use clap::{Args, Subcommand};
use halo_flight::policy::mlp::{Workspace, Workspace32};
use halo_flight::policy::nncs::{nncs_obs, NNCS_HEADS};
use halo_flight::policy::planner::Nets;
use halo_flight::policy::Policy;
use halo_learn::env::{Action, InspectionConfig, VecEnv};
use halo_learn::ppo::greedy_action;
use halo_physics::chief::TumbleMode;
use halo_physics::constants::MEAN_MOTION_RADPS;
use halo_physics::cwh::{state6, State6};
use halo_physics::random::unit_by_rejection;
use halo_proto::ControllerKind;
use halo_rta::episode::{
    inside_safe_set, peers_of, run_attitude_episode, run_episode, AttitudeEpisode, AttitudePrimary,
    Episode, Primary, StepTimes,
};
use halo_rta::{Model, Rta, RtaState};
use halo_world::bench::{cwh_only, full_world};
use halo_world::scenario::{ClockMode, Scenario, TranslationModel};
use nalgebra::{UnitQuaternion, Vector3};
use serde_json::json;
use std::f64::consts::PI;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: BenchCommand,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Deputy-steps per second of the world models on one core (in process).
    Dynamics {
        /// Deputies in the world.
        #[arg(long, default_value_t = 16)]
        deputies: usize,
        /// Ticks per model.
        #[arg(long, default_value_t = 20_000)]
        ticks: u64,
        /// Print one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Sensor-publish → actuator-command latency across processes over zenoh, and the lockstep tick rate.
    Loop {
        /// Deputy counts to measure, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1,4,16")]
        agents: Vec<u32>,
        /// Lockstep ticks per run.
        #[arg(long, default_value_t = 5_000)]
        ticks: u64,
        #[arg(long)]
        json: bool,
    },
    /// NNCS forward pass (observation → thrust) time and heap allocations per call.
    Nncs {
        #[arg(long, default_value = "balanced")]
        policy: String,
        #[arg(long, default_value_t = 100_000)]
        calls: u64,
        #[arg(long)]
        json: bool,
    },
    /// Single-agent inspection environment steps per second on one core (random discrete actions).
    Env {
        /// Environment steps to time.
        #[arg(long, default_value_t = 2_000_000)]
        steps: u64,
        /// Copies stepped together (a vectorised environment).
        #[arg(long, default_value_t = 16)]
        copies: usize,
        /// Chief tumble mode.
        #[arg(long, value_parser = tumble_modes(), default_value = "static-hill")]
        tumble: halo_physics::chief::TumbleMode,
        #[arg(long)]
        json: bool,
    },
    /// Time one RTA filter step over closed-loop episodes with unsafe primary controllers.
    Rta {
        /// Constraint set: inspection-1v1 or multi.
        #[arg(long, default_value = "inspection-1v1")]
        set: String,
        /// Deputies flying together (each filters its own command).
        #[arg(long, default_value_t = 1)]
        deputies: usize,
        /// Filter steps to time (at least), per channel.
        #[arg(long, default_value_t = 100_000)]
        steps: u64,
        /// Times to repeat the (deterministic) workload; `max_us_fastest_repeat`
        /// is the largest over steps of each step's fastest repeat, which
        /// filters out interruptions by the OS or the hypervisor.
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        #[arg(long)]
        json: bool,
    },
}

fn machine() -> serde_json::Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    json!({
        "cpu": cpu,
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "release_build": !cfg!(debug_assertions),
    })
}

pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        BenchCommand::Dynamics {
            deputies,
            ticks,
            json,
        } => {
            anyhow::ensure!(
                deputies >= 1 && ticks >= 1,
                "--deputies and --ticks must be ≥ 1"
            );
            super::warn_if_debug("bench");
            // CWH-only gets many more ticks: it is ~1000× cheaper.
            let cwh = cwh_only(deputies, ticks * 50);
            let six = full_world(TranslationModel::Cwh, deputies, ticks);
            let j2 = full_world(TranslationModel::J2, deputies, ticks / 4 + 1);
            emit(
                &json!({
                    "bench": "dynamics",
                    "deputies": deputies,
                    "cwh_deputy_steps_per_s": cwh.deputy_steps_per_s,
                    "cwh_6dof_inspection_deputy_steps_per_s": six.deputy_steps_per_s,
                    "j2_6dof_inspection_deputy_steps_per_s": j2.deputy_steps_per_s,
                    "runs": [cwh, six, j2],
                    "machine": machine(),
                }),
                json,
            );
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Env {
            steps,
            copies,
            tumble,
            json,
        } => {
            anyhow::ensure!(
                steps >= 1000 && (1..=4096).contains(&copies),
                "--steps must be ≥ 1000 and --copies in [1, 4096]"
            );
            super::warn_if_debug("bench");
            emit(&env_bench(steps, copies, tumble), json);
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Nncs {
            policy,
            calls,
            json,
        } => bench_nncs(&policy, calls, json),
        BenchCommand::Rta {
            set,
            deputies,
            steps,
            repeats,
            json,
        } => bench_rta(&set, deputies, steps, repeats, json),
        BenchCommand::Loop {
            agents,
            ticks,
            json,
        } => {
            anyhow::ensure!(
                !agents.is_empty() && agents.iter().all(|&n| (1..=256).contains(&n)),
                "--agents must list counts in [1, 256]"
            );
            anyhow::ensure!(ticks >= 10, "--ticks must be ≥ 10");
            super::warn_if_debug("bench");
            let mut runs = Vec::new();
            for n in agents {
                let mut sc = Scenario::default();
                sc.agents.count = n;
                sc.agents.controller = ControllerKind::None;
                sc.clock.mode = ClockMode::Lockstep;
                sc.mission.max_time_s = ticks as f64 * sc.mission.dt_s;
                sc.mission.end_on_coverage = false;
                let dir = std::env::temp_dir()
                    .join(format!("halo-bench-loop-{}-{n}", std::process::id()));
                let launch = Launch {
                    scenario: sc,
                    out: dir.clone(),
                    mission: format!("bench-{}-{n}", std::process::id()),
                    lease_ms: 10_000,
                    progress: false,
                    plant_secret: None,
                    relays: false,
                    insecure: false,
                    logins: None,
                };
                let s = super::runtime()?.block_on(launch_mission(&launch))?;
                anyhow::ensure!(
                    s.ok,
                    "benchmark run with {n} deputies failed; logs in {}",
                    dir.display()
                );
                let lat = &s.timing.sensor_to_command;
                runs.push(json!({
                    "agents": n,
                    "ticks": s.steps,
                    "latency_median_us": lat.median_us,
                    "latency_p99_us": lat.p99_us,
                    "latency_max_us": lat.max_us,
                    "samples": lat.count,
                    "lockstep_tick_rate_hz": s.timing.tick_rate_hz,
                }));
                let _ = std::fs::remove_dir_all(&dir);
            }
            emit(
                &json!({ "bench": "loop", "runs": runs, "machine": machine() }),
                json,
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Steps per second of the inspection environment on this thread, with
/// random discrete actions (a fixed xorshift stream) and automatic resets.
fn env_bench(steps: u64, copies: usize, tumble: TumbleMode) -> serde_json::Value {
    let cfg = InspectionConfig {
        tumble,
        ..InspectionConfig::default()
    };
    let mut env = VecEnv::new(cfg, copies, 1);
    let (mut obs, mut infos) = (Vec::with_capacity(copies), Vec::with_capacity(copies));
    env.reset(&mut obs);
    let mut actions = vec![Action::Discrete(13); copies];
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut episodes = 0u64;
    let mut done = 0u64;
    let t0 = std::time::Instant::now();
    while done < steps {
        for a in actions.iter_mut() {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            *a = Action::Discrete((rng % 27) as u8);
        }
        env.step(&actions, &mut obs, &mut infos);
        episodes += infos.iter().filter(|i| i.terminated || i.truncated).count() as u64;
        done += copies as u64;
    }
    let wall = t0.elapsed().as_secs_f64();
    json!({
        "bench": "env",
        "task": "inspection",
        "tumble": tumble.as_str(),
        "copies": copies,
        "steps": done,
        "episodes_finished": episodes,
        "wall_s": wall,
        "steps_per_s": done as f64 / wall,
        "threads": 1,
        "machine": machine(),
    })
}

/// Time the NNCS's forward pass and greedy action, as flown (f32,
/// `MlpF32`) and in f64 (`Mlp`), on the same observations; count heap
/// allocations per call and the calls whose actions differ.
fn bench_nncs(policy_name: &str, calls: u64, json_out: bool) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(calls >= 1000, "--calls must be ≥ 1000");
    let nets = Nets::from_policy(&Policy::open(policy_name)?)?;
    let (net, net32) = (nets.nncs.clone(), nets.nncs_f32.clone());
    let (mut ws, mut ws32) = (Workspace::default(), Workspace32::default());
    let n = MEAN_MOTION_RADPS;
    let (mut t64, mut t32) = (
        Vec::with_capacity(calls as usize),
        Vec::with_capacity(calls as usize),
    );
    let (mut sink, mut differ) = (0usize, 0u64);
    // Warm-up sizes the workspaces once.
    let _ = net.forward(&[0.0; 14], &mut ws);
    let _ = net32.forward(&[0.0; 14], &mut ws32);
    let allocs_before = crate::alloc_count();
    for k in 0..calls {
        let phase = k as f64 * 1e-3;
        let r = nalgebra::Vector3::new(60.0 * phase.cos(), 60.0 * phase.sin(), 10.0);
        let v = nalgebra::Vector3::new(0.01, -0.02, 0.0);
        let wp = nalgebra::Vector3::new(0.0, 60.0, 0.0);
        let obs = nncs_obs(n, &r, &v, &wp, 600.0 - (k % 500) as f64);
        let t = Instant::now();
        let a32 = greedy_action(net32.forward(&obs, &mut ws32), &NNCS_HEADS);
        t32.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        let a64 = greedy_action(net.forward(&obs, &mut ws), &NNCS_HEADS);
        t64.push(t.elapsed().as_secs_f64() * 1e6);
        sink = sink.wrapping_add(a32);
        differ += u64::from(a32 != a64);
    }
    let allocs = crate::alloc_count() - allocs_before;
    // The timings were reserved up front, so the loop itself allocates nothing.
    let stats = |times: &mut Vec<f64>| {
        times.sort_by(f64::total_cmp);
        let q = |p: f64| times[((p * times.len() as f64) as usize).min(times.len() - 1)];
        (q(0.5), q(0.99), times[times.len() - 1])
    };
    let ((m32, p32, x32), (m64, p64, x64)) = (stats(&mut t32), stats(&mut t64));
    let v = json!({
        "policy": nets.name, "sizes": net.sizes(), "calls": calls,
        "median_us": m32, "p99_us": p32, "max_us": x32,
        "f64": {"median_us": m64, "p99_us": p64, "max_us": x64},
        "speedup_median": m64 / m32,
        "actions_differing": differ,
        "allocations_per_call": allocs as f64 / (2 * calls) as f64,
        "release_build": !cfg!(debug_assertions), "checksum": sink,
    });
    emit(&v, json_out);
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
        unit_by_rejection(|| self.uniform(-1.0, 1.0), 0.1)
    }
}

/// `k` deputies drawn until all are inside the safe set of `set`.
fn safe_initial(set: &str, k: usize, rng: &mut Lcg, m: &Model) -> anyhow::Result<Vec<State6>> {
    let mut probe = Rta::new(set, *m, 20.0)?;
    loop {
        let xs: Vec<State6> = (0..k)
            .map(|_| {
                let p = rng.dir() * rng.uniform(30.0, 200.0);
                let v = rng.dir() * rng.uniform(0.0, 0.2);
                state6(&p, &v)
            })
            .collect();
        if inside_safe_set(&mut probe, &xs, Vector3::x()) {
            return Ok(xs);
        }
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

fn bench_rta(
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
    super::warn_if_debug("bench rta");
    let m = super::rta::model(1.0);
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
    let s0 = RtaState::of_state6(&sample[0], Vector3::x()).with_peers(peers);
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
    emit(&value, json_out);
    Ok(ExitCode::SUCCESS)
}
