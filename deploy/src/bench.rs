//! `halo bench`: measurements that print one JSON object on stdout.

use crate::cli::{BenchArgs, BenchCommand};
use crate::up::{launch_mission, Launch};
use halo_learn::env::{Action, InspectionConfig, VecEnv};
use halo_physics::chief::TumbleMode;
use halo_proto::ControllerKind;
use halo_world::bench::{cwh_only, full_world};
use halo_world::scenario::{ClockMode, Scenario, TranslationModel};
use serde_json::json;
use std::process::ExitCode;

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

fn emit(value: serde_json::Value, json_out: bool) {
    if json_out {
        println!("{value}");
    } else {
        println!(
            "{}",
            serde_json::to_string_pretty(&value).unwrap_or_default()
        );
    }
}

pub async fn bench(args: BenchArgs) -> anyhow::Result<ExitCode> {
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
            if cfg!(debug_assertions) {
                eprintln!(
                    "warning: debug build; benchmark with `cargo run --release -- bench ...`"
                );
            }
            // CWH-only gets many more ticks: it is ~1000× cheaper.
            let cwh = cwh_only(deputies, ticks * 50);
            let six = full_world(TranslationModel::Cwh, deputies, ticks);
            let j2 = full_world(TranslationModel::J2, deputies, ticks / 4 + 1);
            emit(
                json!({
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
            if cfg!(debug_assertions) {
                eprintln!(
                    "warning: debug build; benchmark with `cargo run --release -- bench ...`"
                );
            }
            emit(env_bench(steps, copies, tumble), json);
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Nncs {
            policy,
            calls,
            json,
        } => crate::learn_cli::bench_nncs(&policy, calls, json),
        BenchCommand::Rta {
            set,
            deputies,
            steps,
            repeats,
            json,
        } => crate::rta_cli::bench(&set, deputies, steps, repeats, json),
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
            if cfg!(debug_assertions) {
                eprintln!(
                    "warning: debug build; benchmark with `cargo run --release -- bench ...`"
                );
            }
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
                };
                let s = launch_mission(&launch).await?;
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
                json!({ "bench": "loop", "runs": runs, "machine": machine() }),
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
