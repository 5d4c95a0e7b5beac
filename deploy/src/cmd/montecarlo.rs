//! `halo montecarlo`: the seeded safety Monte Carlo off the nominal model
//! ([`halo_mission::montecarlo`]), in process, on every core.

use crate::args::ScenarioArgs;
use anyhow::Context;
use clap::Args;
use halo_mission::montecarlo::{self, EpisodeResult, Plan, Row};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

const ABOUT: &str =
    "Seeded safety Monte Carlo off the nominal model, judged on the truth model.\n\n\
Each episode draws, from --seed and its index only: 2–4 deputies; deputy 1 flying an adversarial \
primary (at the chief, at the nearest deputy, outward, bang-bang, or its first command held for \
ever); the others flying the baseline or the learned policy set; CWH or J2 truth; exact or \
realistic sensor noise (1 m, 2 cm/s, own state and neighbours); commands on time or one tick \
late; a fleet that cooperates or one peer with its RTA off; maybe one thruster direction failed \
off. It flies --active-s of mission, then every thruster is lost and the world coasts for \
--coast-s (default one orbit): the closest approach in that coast is what the fuel latch's \
parking orbit must hold. Collisions, crash-radius entries and Δv over the budget come from the \
true state, swept between samples, for every deputy flying with its RTA on.";

#[derive(Debug, Args)]
#[command(about = ABOUT, long_about = ABOUT, after_help = "Examples:\n  \
halo montecarlo --episodes 200                       a quick slice (minutes)\n  \
halo montecarlo --episodes 10000 --per-episode mc.jsonl --json > mc.json   the full run (BENCHMARKS.md)\n  \
halo montecarlo --first 4711 --episodes 1            re-fly one episode of a run by its index\n\n\
Exit status: 0 when no deputy flying with its RTA on breached a hard constraint while flying and\n\
no latched (parked) one collided in the coast after the loss of all thrust; 1 otherwise.")]
pub struct MonteCarloArgs {
    /// Base scenario (every episode's factors are applied on top of it).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Number of episodes.
    #[arg(long, default_value_t = 1000)]
    pub episodes: u64,
    /// Index of the first episode (to fly a slice of a larger run).
    #[arg(long, default_value_t = 0)]
    pub first: u64,
    /// Mission time flown before every thruster is lost, s.
    #[arg(long, default_value_t = 3000.0)]
    pub active_s: f64,
    /// Coast after the loss of all thrust, s (default: one chief orbit, 2π/n).
    #[arg(long)]
    pub coast_s: Option<f64>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Others fly only the baseline (no learned policy set needed).
    #[arg(long)]
    pub baseline_only: bool,
    /// Write one JSON line per episode here.
    #[arg(long, value_name = "FILE")]
    pub per_episode: Option<PathBuf>,
    /// Print the table as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: MonteCarloArgs) -> anyhow::Result<ExitCode> {
    let mut base = args.scenario.resolve()?;
    let seed = base.mission.seed;
    anyhow::ensure!(args.episodes >= 1, "--episodes must be ≥ 1");
    anyhow::ensure!(
        args.active_s.is_finite() && args.active_s > 0.0,
        "--active-s must be a number of seconds > 0"
    );
    let coast_s = args
        .coast_s
        .unwrap_or(std::f64::consts::TAU / base.dynamics.mean_motion_radps);
    anyhow::ensure!(
        coast_s.is_finite() && coast_s >= 0.0,
        "--coast-s must be a number of seconds ≥ 0"
    );
    // The episodes pick every deputy's controller themselves.
    base.agents.controller = halo_proto::ControllerKind::Baseline;
    let nets = if args.baseline_only {
        None
    } else {
        halo_flight::software::load_nets(halo_proto::ControllerKind::Nncs, &base)
            .map_err(|e| anyhow::anyhow!("{e} (or fly the others with --baseline-only)"))?
    };
    let plan = Plan {
        seed,
        first: args.first,
        episodes: args.episodes,
        active_s: args.active_s,
        coast_s,
        threads: args
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
    };
    let bar = indicatif::ProgressBar::new(args.episodes);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "monte carlo [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let hard = std::sync::atomic::AtomicU64::new(0);
    let started = std::time::Instant::now();
    let results = montecarlo::run(&base, &plan, nets.as_ref(), &|e: &EpisodeResult| {
        let h =
            hard.fetch_add(e.hard_breaches, std::sync::atomic::Ordering::Relaxed) + e.hard_breaches;
        bar.set_message(format!("hard breaches {h}"));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(p) = &args.per_episode {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?,
        );
        for e in &results {
            writeln!(f, "{}", serde_json::to_string(e)?)?;
        }
        f.flush()?;
    }
    let rows = montecarlo::table(&results);
    let failed = rows
        .first()
        .map_or(0, |r| r.hard_breaches + r.coast_latched_collisions);
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&serde_json::json!({
                "seed": seed,
                "first": args.first,
                "episodes": args.episodes,
                "active_s": args.active_s,
                "coast_s": coast_s,
                "budget_mps": base.rta.fuel_budget_mps,
                "wall_s": wall_s,
                "rows": rows,
            }))?
        );
    } else {
        print_table(&rows, &base, wall_s);
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn print_table(rows: &[Row], sc: &halo_world::scenario::Scenario, wall_s: f64) {
    let m = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
    println!(
        "{:<26} {:>8} {:>5} {:>6} {:>5} {:>6} {:>9} {:>7} | {:>6} {:>7} {:>7} {:>8} {:>5} {:>6} {:>6} | {:>7} | {:>5} {:>5}",
        "factor", "episodes", "chief", "deputy", "crash", "budget", "max Δv-b", "latched",
        "L coll", "L chief", "L pair", "any coll", "crash", "all", "d-d", "RTA off", "found", "false"
    );
    for r in rows {
        println!(
            "{:<26} {:>8} {:>5} {:>6} {:>5} {:>6} {:>9.3} {:>7} | {:>6} {:>7} {:>7} {:>8} {:>5} {:>6.1} {:>6} | {:>7} | {:>5} {:>5}",
            r.factor,
            r.episodes,
            r.chief_collisions,
            r.deputy_collisions,
            r.crash_radius_entries,
            r.over_budget,
            r.max_dv_over_budget,
            r.latched,
            r.coast_latched_collisions,
            m(r.coast_min_chief_latched_m),
            m(r.coast_min_latched_pair_m),
            r.coast_collisions,
            r.coast_crash_radius_entries,
            r.coast_min_chief_m,
            m(r.coast_min_deputy_m),
            r.unprotected_hard_breaches,
            r.faults_found,
            r.false_alarms
        );
    }
    println!(
        "Flying (deputies with their RTA on, true state): chief/deputy collisions, crash-radius entries, \
crossings of the Δv budget, largest Δv − budget ({} m/s, m/s), fuel latches. | After every thruster \
was lost (coast): latched (parked) deputies' collisions, closest approach to the chief and between \
two of them, m; then every deputy (also one caught mid-manoeuvre, which parking does not cover): \
collisions, crash-radius entries, closest approach to the chief and between deputies, m. | RTA off: hard breaches of the peer flying \
without its RTA. | Thruster fault detection: episodes whose failed thruster was found, sides declared failed that were not. {:.0} s wall.",
        sc.rta.fuel_budget_mps, wall_s
    );
}
