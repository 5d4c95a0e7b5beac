//! `halo up`: fly a whole mission on this machine (see [`crate::launch`]).

use crate::args::ScenarioArgs;
use crate::launch::{default_out, launch_mission, Launch, Summary};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
halo up                                   the default mission: 3 deputies, shipped policy `balanced`, lockstep\n  \
halo up --agents 5 --tumble chaotic --seed 7\n  \
halo up --controller baseline --model j2\n  \
halo up --task docking                    one deputy docks with the chief (policy `docking`, RTA `docking`)\n  \
halo up --clock realtime:20 --max-time 3600   watch it fly (and command it: `halo ground rta ...`)\n  \
halo up --set sensors.position_sigma_m=1 --set rta.params.speed_limit.v0_mps=0.3\n  \
halo keys --out k --agents 4 && halo up --plant-keys k   a 4th deputy may join by hand:\n  \
    halo agent --id 4 --plant-key-file k/plant-key-4 --radio-login k/radio-deputy-4 --mission … --plant … --radio … (see processes.json)\n\n\
The radio is secured by default: every process, and the operator (`halo ground … --run DIR` finds\n\
DIR/auth/radio-operator), logs in with its own fresh login from the run folder's auth/; --insecure opens it.\n\
Writes runs/<UTC time>-<pid>/ (or --out DIR): summary.json, world.json, ground.json, telemetry, logs.\n\
Exit status: 0 when every process stopped cleanly and no hard constraint (collision, crash radius,\n\
Δv budget) was breached on the true state; 1 otherwise.")]
pub struct UpArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output folder for summary.json, world.json, telemetry and logs (default: runs/<UTC timestamp>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print summary.json on stdout instead of the human summary.
    #[arg(long)]
    pub json: bool,
    /// Zenoh namespace of this run (default: unique per run).
    #[arg(long)]
    pub mission: Option<String>,
    /// Zenoh lease, ms, for every process of the run.
    #[arg(long, default_value_t = 10_000)]
    pub lease_ms: u64,
    /// Use the plant-bus secret in DIR/plant-secret (from `halo keys`) instead of a fresh one, so a deputy started by hand (`halo agent --plant-key-file DIR/plant-key-<id>`) can join the run.
    #[arg(long, value_name = "DIR")]
    pub plant_keys: Option<PathBuf>,
    /// Route every radio link through a fault-injecting relay so `halo fault` can cut, stall or slow it (a fault plan with a link fault does this by itself).
    #[arg(long)]
    pub faults: bool,
    /// Fly with an open radio: no logins, no access control, so anyone who
    /// reaches the ground station's endpoint may command every deputy.
    /// By default each process (and the operator) gets a fresh login of its
    /// own in the run folder's auth/ (owner-only files).
    #[arg(long)]
    pub insecure: bool,
}

pub fn run(args: UpArgs) -> anyhow::Result<ExitCode> {
    let scenario = args.scenario.resolve()?;
    anyhow::ensure!(
        scenario.agents.count >= 1,
        "agents.count = 0: `halo up` needs at least one deputy (--agents N)"
    );
    // Refuse a missing or mismatched policy, or an RTA the scenario
    // misconfigures, here, before any process starts.
    halo_flight::software::load_nets(scenario.agents.controller, &scenario)
        .map_err(|e| anyhow::anyhow!("{e} (or fly `--controller baseline`)"))?;
    halo_flight::safety::build_rta(&scenario)?;
    for (i, f) in scenario.faults.iter().enumerate() {
        f.check_fleet(scenario.agents.count)
            .map_err(|e| anyhow::anyhow!("faults[{i}]: {e}"))?;
    }
    let launch = Launch {
        scenario,
        out: args.out.clone().unwrap_or_else(default_out),
        mission: args
            .mission
            .clone()
            .unwrap_or_else(|| format!("up-{}", std::process::id())),
        lease_ms: args.lease_ms,
        progress: true,
        relays: args.faults,
        plant_secret: match &args.plant_keys {
            Some(d) => super::keys::load_secret(Some(&d.join("plant-secret")))?,
            None => None,
        },
        insecure: args.insecure,
        logins: args
            .plant_keys
            .as_deref()
            .and_then(halo_link::auth::RunLogins::find),
    };
    let summary = super::runtime()?.block_on(launch_mission(&launch))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_human(&summary, &launch.out);
    }
    Ok(if summary.ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn print_human(s: &Summary, out: &Path) {
    println!(
        "mission ended ({}) at t = {:.0} s after {} steps, {:.1} s wall ({})",
        s.end_reason.as_str(),
        s.sim_time_s,
        s.steps,
        s.wall_time_s,
        s.clock
    );
    let v = &s.violations;
    let docking = s.task == "docking";
    if docking {
        println!(
            "safety (true state): {} hard breaches — crashes at the port {}, deputy collisions {}, over Δv budget {}; soft: speed-limit ticks {}, body-rate ticks {}",
            s.hard_violations, v.docking_crash, v.deputy_collision, v.fuel_budget, v.speed_limit, v.body_rate
        );
    } else {
        println!(
            "coverage {:.1} %   collisions {}",
            100.0 * s.coverage_fraction,
            s.collisions
        );
        println!(
            "safety (true state): {} hard breaches — chief collisions {}, deputy collisions {}, crash-radius entries {}, over Δv budget {}; soft: speed-limit ticks {}, body-rate ticks {}",
            s.hard_violations, v.chief_collision, v.deputy_collision, v.keep_out, v.fuel_budget, v.speed_limit, v.body_rate
        );
    }
    if s.plant_bus.refused_commands > 0 {
        println!(
            "plant bus: refused {} actuator commands that did not come from the commanded deputy's own process {:?}",
            s.plant_bus.refused_commands, s.plant_bus.refused_by_deputy
        );
    }
    if !s.rta_missing.is_empty() {
        println!(
            "no RTA record from deputies {:?} (killed?): their RTA counts are missing",
            s.rta_missing
        );
    }
    if docking {
        print_approaches(s);
    } else {
        print_inspectors(s);
    }
    for p in s.processes.iter().filter(|p| p.outcome.failed()) {
        println!(
            "process {}{} failed: {:?} (log: {})",
            p.role,
            p.id.map(|i| format!(" {i}")).unwrap_or_default(),
            p.outcome,
            p.log
        );
    }
    println!("summary: {}", out.join("summary.json").display());
}

fn status(a: &halo_world::world::DeputyReport) -> String {
    serde_json::to_value(a.status)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Each deputy's docking approach: how and when it ended, at what speed.
fn print_approaches(s: &Summary) {
    println!(
        "{:>6}  {:>6}  {:>13}  {:>9}  {:>9}  {:>15}  {:>13}",
        "deputy", "status", "approach", "at [s]", "Δv [m/s]", "arrival [m/s]", "braking ticks"
    );
    for a in &s.agents {
        let Some(ap) = &a.approach else { continue };
        let opt = |x: Option<f64>, p: usize| x.map_or("-".into(), |x| format!("{x:.p$}"));
        println!(
            "{:>6}  {:>6}  {:>13}  {:>9}  {:>9.3}  {:>15}  {:>13}",
            a.id,
            status(a),
            ap.outcome.as_str(),
            opt(ap.ended_at_s, 0),
            a.delta_v_mps,
            opt(ap.arrival_speed_mps, 3),
            ap.initial_excess_ticks
        );
    }
}

fn print_inspectors(s: &Summary) {
    println!(
        "{:>6}  {:>6}  {:>9}  {:>6}  {:>13}  {:>14}",
        "deputy", "status", "Δv [m/s]", "points", "min chief [m]", "min deputy [m]"
    );
    for a in &s.agents {
        let md = a
            .min_deputy_distance_m
            .map(|d| format!("{d:.1}"))
            .unwrap_or_else(|| "-".into());
        println!(
            "{:>6}  {:>6}  {:>9.3}  {:>6}  {:>13.1}  {:>14}",
            a.id,
            status(a),
            a.delta_v_mps,
            a.points_inspected,
            a.min_chief_distance_m,
            md
        );
    }
}
