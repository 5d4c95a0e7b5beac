//! Evaluation: seeded episodes of a task, flown in process (no zenoh) by
//! the real world models and flight software (RTA included), and the
//! metrics `halo eval` prints; plus the NNCS's own `waypoint` evaluation
//! and the flat policies' episodes on their training environments.

use crate::env::InspectionConfig;
use crate::error::{ensure, LearnError};
use crate::metrics::{iqm, percentile, Milestones, Until, COVERAGE_AT_S};
use crate::mlp::Workspace;
use crate::objective::Objective;
use crate::ppo::greedy_action;
use crate::progress::Progress;
use crate::waypoint::{WaypointConfig, WaypointEnv};
use halo_flight::policy::nncs::{nncs_thrust, NNCS_HEADS, NNCS_OBS_LEN};
use halo_flight::policy::planner::{nncs_spec, Nets};
use halo_flight::policy::Policy;
use halo_flight::policy::PolicySet;
use halo_flight::software::SetupError;
use halo_mission::Mission;
use halo_physics::chief::TumbleMode;
use halo_physics::inspection::CameraPointing;
use halo_proto::ControllerKind;
use halo_world::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to evaluate (the options of `halo eval`).
#[derive(Debug, Clone)]
pub struct EvalRequest {
    /// Policy set (name under models/, or a directory); implies `nncs`.
    pub policy: Option<String>,
    pub controller: Option<ControllerKind>,
    pub task: Task,
    pub episodes: usize,
    /// Episode k flies mission seed `seed + k`.
    pub seed: u64,
    pub agents: Option<u32>,
    pub tumble: Option<TumbleMode>,
    /// RTA set (`off` for none).
    pub rta: Option<String>,
    /// The scenario to start from (default: the built-in reference one).
    pub scenario: Option<Scenario>,
    /// Store the result in the policy's manifest (`metrics.<task>`), with
    /// the revision and command that evaluated it.
    pub write_metrics: Option<crate::store::Provenance>,
    /// Also write every episode's outcome here, one JSON line each, in seed order.
    pub per_episode: Option<PathBuf>,
    /// End each episode at the coverage target, or fly it to the time limit.
    pub until: Until,
}

/// An evaluation's result: the JSON `halo eval --json` prints, and one
/// paragraph for people.
#[derive(Debug, Clone)]
pub struct EvalReport {
    pub value: serde_json::Value,
    pub human: String,
}

/// Greedy performance on held-out `waypoint` episodes.
#[derive(Debug, Clone, Serialize)]
pub struct WaypointEval {
    pub episodes: u32,
    pub return_mean: f64,
    pub delta_v_per_hop_mps: f64,
    pub miss_median_m: f64,
    pub miss_p90_m: f64,
    pub interventions_per_hop: f64,
}

/// Fly `episodes` held-out `waypoint` episodes (seeds 10⁹ + k) with a
/// thrust law `act(obs) → thrust (N)`.
pub fn eval_waypoint(
    cfg: &WaypointConfig,
    episodes: u32,
    mut act: impl FnMut(&[f64]) -> nalgebra::Vector3<f64>,
) -> Result<WaypointEval, halo_rta::RtaError> {
    use crate::ppo::ContinuousEnv;
    let mut env = WaypointEnv::new(cfg.clone())?;
    let mut obs = [0.0; NNCS_OBS_LEN];
    let (mut ret, mut dv, mut hops, mut int) = (0.0, 0.0, 0usize, 0u64);
    let mut misses = Vec::new();
    let u_max = halo_physics::constants::THRUST_MAX_N;
    for k in 0..episodes as u64 {
        ContinuousEnv::reset(&mut env, 1_000_000_000 + k, &mut obs);
        loop {
            let u = act(&obs) / u_max;
            let (r, term, trunc) = ContinuousEnv::step(&mut env, &[u.x, u.y, u.z], &mut obs);
            ret += r;
            if term || trunc {
                break;
            }
        }
        dv += env.delta_v_mps();
        hops += env.misses_m().len();
        misses.extend_from_slice(env.misses_m());
        int += env.interventions;
    }
    let h = hops.max(1) as f64;
    Ok(WaypointEval {
        episodes,
        return_mean: ret / episodes.max(1) as f64,
        delta_v_per_hop_mps: dv / h,
        miss_median_m: percentile(&misses, 50.0),
        miss_p90_m: percentile(&misses, 90.0),
        interventions_per_hop: int as f64 / h,
    })
}

/// The hand-written comparison for the NNCS: fire the level nearest the
/// CW correction owed on each axis, with a deadband (no learning).
pub fn quantised_cw(obs: &[f64]) -> nalgebra::Vector3<f64> {
    use halo_flight::policy::nncs::LEVELS;
    let u_max = halo_physics::constants::THRUST_MAX_N;
    // Feature units (0.1 m/s) per full-thrust 1 s pulse.
    let q = u_max / halo_physics::constants::DEPUTY_MASS_KG / 0.1;
    let axis = |x: f64| {
        if x.abs() < 0.08 {
            return 0.0;
        }
        LEVELS
            .iter()
            .copied()
            .min_by(|a, b| (x - a * q).abs().total_cmp(&(x - b * q).abs()))
            .unwrap_or(0.0)
    };
    nalgebra::Vector3::new(axis(obs[6]), axis(obs[7]), axis(obs[8])) * u_max
}

/// An evaluation / training task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// One deputy, translational (camera always on the chief).
    Inspection,
    /// Several deputies sharing coverage (3 by default), translational.
    InspectionMulti,
    /// Camera along body +x: attitude flown by the deputy's pointing
    /// controller and filtered by the attitude RTA.
    #[serde(rename = "inspection-6dof")]
    Inspection6dof,
    /// Dock with the chief under the speed limit (`docking`).
    Docking,
    /// The NNCS's own task: reach commanded viewpoints on time (`waypoint`).
    Waypoint,
}

impl Task {
    /// Every task, in declaration order.
    pub const ALL: [Task; 5] = [
        Task::Inspection,
        Task::InspectionMulti,
        Task::Inspection6dof,
        Task::Docking,
        Task::Waypoint,
    ];

    /// One line on the task (for command-line help).
    pub fn help(self) -> &'static str {
        match self {
            Task::Inspection => "One deputy, translational (camera always on the chief)",
            Task::InspectionMulti => {
                "Several deputies sharing coverage (3 by default), translational"
            }
            Task::Inspection6dof => {
                "Camera along body +x: attitude flown by the deputy's pointing controller and filtered by the attitude RTA"
            }
            Task::Docking => "Dock with the chief under the speed limit",
            Task::Waypoint => "The NNCS's own task: reach commanded viewpoints on time",
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Task::Inspection => "inspection",
            Task::InspectionMulti => "inspection-multi",
            Task::Inspection6dof => "inspection-6dof",
            Task::Docking => "docking",
            Task::Waypoint => "waypoint",
        }
    }

    pub fn default_agents(self) -> u32 {
        match self {
            Task::InspectionMulti => 3,
            _ => 1,
        }
    }

    /// The mission scenario of episode `seed`.
    pub fn scenario(
        self,
        base: &Scenario,
        seed: u64,
        agents: Option<u32>,
        tumble: Option<TumbleMode>,
    ) -> Scenario {
        let mut sc = base.clone();
        sc.mission.seed = seed;
        sc.agents.count = agents.unwrap_or(self.default_agents());
        if let Some(t) = tumble {
            sc.chief.tumble = t;
        }
        sc.inspection.camera = match self {
            Task::Inspection6dof => CameraPointing::Body,
            _ => CameraPointing::ChiefPointing,
        };
        sc
    }
}

/// Per-episode outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    pub seed: u64,
    pub success: bool,
    pub coverage: f64,
    pub delta_v_mps: f64,
    /// Times and Δv to 95 % and 99 %, coverage at fixed times.
    #[serde(flatten)]
    pub milestones: Milestones,
    /// Each deputy's Δv, m/s, by id.
    #[serde(default)]
    pub delta_v_per_deputy_mps: Vec<f64>,
    /// Crash-radius entries plus collisions (each also apart, below).
    pub crashes: u32,
    #[serde(default)]
    pub crash_radius_entries: u32,
    /// Chief contacts and deputy–deputy collisions.
    #[serde(default)]
    pub collisions: u32,
    /// Hard-constraint breaches on the true state (collisions, crash
    /// radius, Δv budget), counted by the world.
    pub violations: u64,
    /// Hard-constraint violations as the deputies' own RTAs saw them.
    pub rta_violations: u64,
    pub rta_interventions: f64,
    pub sim_time_s: f64,
}

/// Fly one evaluation episode.
pub fn episode(sc: &Scenario, nets: Option<&PolicySet>) -> Result<EpisodeOutcome, SetupError> {
    let mut m = Mission::with_nets(sc, nets)?;
    let mut milestones = Milestones::new();
    while !m.done() {
        m.step()?;
        let w = m.world();
        let dv: f64 = w.deputies().map(|d| d.delta_v_mps).sum();
        milestones.observe(w.t_s, sc.mission.dt_s, w.coverage_fraction(), dv);
    }
    let rta_violations: u64 = m.crew.values().map(|f| f.hard_violations()).sum();
    let run = m.finish();
    let k = run.agents.len().max(1) as f64;
    let violations = run.breaches.hard();
    let entries = run.agents.iter().map(|a| a.keep_out_entries).sum::<u32>();
    Ok(EpisodeOutcome {
        seed: sc.mission.seed,
        success: run.coverage_fraction >= sc.mission.coverage_target && violations == 0,
        coverage: run.coverage_fraction,
        delta_v_mps: run.agents.iter().map(|a| a.delta_v_mps).sum(),
        milestones,
        delta_v_per_deputy_mps: run.agents.iter().map(|a| a.delta_v_mps).collect(),
        // A crash: a collision, or entering the 15 m inspection crash radius.
        crashes: run.collisions + entries,
        crash_radius_entries: entries,
        collisions: run.collisions,
        violations,
        rta_violations,
        rta_interventions: run.rta.iter().map(|r| r.interventions as f64).sum::<f64>() / k,
        sim_time_s: run.sim_time_s,
    })
}

/// The summary `halo eval --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct EvalSummary {
    pub task: String,
    pub controller: String,
    pub policy: Option<String>,
    pub agents: u32,
    pub tumble: String,
    pub episodes: usize,
    pub success_rate: f64,
    pub coverage_mean: f64,
    pub coverage_iqm: f64,
    /// Total Δv of the fleet per episode, m/s.
    pub delta_v_mean_mps: f64,
    pub delta_v_p90_mps: f64,
    /// `coverage`: each episode ended at the coverage target (then every
    /// controller that reaches it scores it); `time`: at the time limit.
    pub until: Until,
    /// Median over episodes that reached 95 % (null if none did).
    pub time_to_95_s: Option<f64>,
    /// Median over episodes that reached 99 %.
    pub time_to_99_s: Option<f64>,
    /// The fleet's Δv on reaching 95 % and 99 %, median over the episodes
    /// that did, m/s.
    pub delta_v_to_95_mps: Option<f64>,
    pub delta_v_to_99_mps: Option<f64>,
    /// Median coverage at each of `metrics::COVERAGE_AT_S` over the
    /// episodes still flying then: (time, coverage, episodes).
    pub coverage_at: Vec<(f64, Option<f64>, usize)>,
    /// Mean Δv per deputy, m/s.
    pub delta_v_per_deputy_mean_mps: f64,
    /// Summed over episodes: all, then crash-radius entries and collisions.
    pub crashes: u32,
    pub crash_radius_entries: u32,
    pub collisions: u32,
    /// Hard-constraint breaches on the true state, summed over episodes.
    pub violations: u64,
    /// Hard-constraint violations the deputies' RTAs saw, summed over episodes.
    pub rta_violations: u64,
    pub rta_interventions_mean: f64,
    /// False when any hard constraint was breached on the true state.
    pub ok: bool,
}

pub fn summarize(
    task: Task,
    sc: &Scenario,
    policy: Option<String>,
    outs: &[EpisodeOutcome],
) -> EvalSummary {
    let n = outs.len().max(1) as f64;
    let cov: Vec<f64> = outs.iter().map(|o| o.coverage).collect();
    let dv: Vec<f64> = outs.iter().map(|o| o.delta_v_mps).collect();
    let median_of = |f: &dyn Fn(&EpisodeOutcome) -> Option<f64>| {
        let v: Vec<f64> = outs.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| percentile(&v, 50.0))
    };
    let coverage_at = COVERAGE_AT_S
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let v: Vec<f64> = outs
                .iter()
                .filter_map(|o| o.milestones.coverage_at.get(i).copied().flatten())
                .collect();
            (t, (!v.is_empty()).then(|| percentile(&v, 50.0)), v.len())
        })
        .collect();
    let per_deputy: Vec<f64> = outs
        .iter()
        .flat_map(|o| o.delta_v_per_deputy_mps.iter().copied())
        .collect();
    EvalSummary {
        until: if sc.mission.end_on_coverage {
            Until::Coverage
        } else {
            Until::Time
        },
        time_to_99_s: median_of(&|o| o.milestones.time_to_99_s),
        delta_v_to_95_mps: median_of(&|o| o.milestones.delta_v_to_95_mps),
        delta_v_to_99_mps: median_of(&|o| o.milestones.delta_v_to_99_mps),
        coverage_at,
        delta_v_per_deputy_mean_mps: per_deputy.iter().sum::<f64>()
            / per_deputy.len().max(1) as f64,
        task: task.as_str().into(),
        controller: sc.agents.controller.as_str().into(),
        policy,
        agents: sc.agents.count,
        tumble: format!("{:?}", sc.chief.tumble),
        episodes: outs.len(),
        success_rate: outs.iter().filter(|o| o.success).count() as f64 / n,
        coverage_mean: cov.iter().sum::<f64>() / n,
        coverage_iqm: iqm(&cov),
        delta_v_mean_mps: dv.iter().sum::<f64>() / n,
        delta_v_p90_mps: percentile(&dv, 90.0),
        time_to_95_s: median_of(&|o| o.milestones.time_to_95_s),
        crashes: outs.iter().map(|o| o.crashes).sum(),
        crash_radius_entries: outs.iter().map(|o| o.crash_radius_entries).sum(),
        collisions: outs.iter().map(|o| o.collisions).sum(),
        violations: outs.iter().map(|o| o.violations).sum(),
        rta_violations: outs.iter().map(|o| o.rta_violations).sum(),
        rta_interventions_mean: outs.iter().map(|o| o.rta_interventions).sum::<f64>() / n,
        ok: outs.iter().all(|o| o.violations == 0),
    }
}

/// Run `episodes` seeded episodes on all cores; outcomes in seed order.
pub fn run_episodes(
    scs: Vec<Scenario>,
    nets: Option<&PolicySet>,
    progress: &dyn Progress,
) -> Result<Vec<EpisodeOutcome>, LearnError> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, 8);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out: Vec<std::sync::Mutex<Option<Result<EpisodeOutcome, LearnError>>>> =
        scs.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(sc) = scs.get(i) else { break };
                let r = episode(sc, nets).map_err(LearnError::from);
                if let Ok(mut slot) = out[i].lock() {
                    *slot = Some(r);
                }
                progress.inc(1);
            });
        }
    });
    out.into_iter()
        .map(|m| {
            m.into_inner()
                .ok()
                .flatten()
                .unwrap_or(Err(LearnError::Panicked("an evaluation episode")))
        })
        .collect()
}

/// `--per-episode FILE`: one JSON line per episode outcome.
pub fn write_per_episode<T: Serialize>(path: Option<&Path>, outs: &[T]) -> Result<(), LearnError> {
    let Some(path) = path else {
        return Ok(());
    };
    let io = |e| LearnError::io(path, e);
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    for o in outs {
        serde_json::to_writer(&mut f, o)?;
        writeln!(f).map_err(io)?;
    }
    f.flush().map_err(io)?;
    Ok(())
}

/// `f` of every seed, on two threads (the machines have 2 cores); results
/// in seed order.
fn par_seeds<T: Send>(seeds: &[u64], f: impl Fn(u64) -> T + Sync) -> Result<Vec<T>, LearnError> {
    let f = &f;
    let results: Vec<T> = std::thread::scope(|s| {
        let hs: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2).max(1))
            .map(|c| s.spawn(move || c.iter().map(|&sd| f(sd)).collect::<Vec<_>>()))
            .collect();
        hs.into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    if results.len() != seeds.len() {
        return Err(LearnError::Panicked("an evaluation episode"));
    }
    Ok(results)
}

/// `halo eval --policy NAME --task inspection|inspection-6dof` for a flat
/// policy: greedy episodes on the reference environment, RTA off unless
/// `--rta SET` (crashes and leaving the bounds end an episode and count
/// as violations).
fn eval_flat(a: &EvalRequest, mut pol: Policy) -> Result<EvalReport, LearnError> {
    use crate::flat::{self, flat_episode};
    let six = a.task == Task::Inspection6dof;
    ensure(a.agents.is_none_or(|k| k == 1), || {
        format!(
            "a flat {} policy flies one deputy; drop --agents",
            a.task.as_str()
        )
    })?;
    ensure(a.scenario.is_none() && a.controller.is_none(), || {
        "a flat policy flies its training environment, not a mission: drop --scenario, --set and --controller".into()
    })?;
    let rta = a.rta.as_deref().filter(|s| *s != "off");
    let cfg = flat_config(a.tumble);
    let name = flat::task_name(six);
    // A continuous network (`halo train --continuous`) flies its mean thrust.
    let continuous = pol
        .manifest
        .networks
        .get(name)
        .is_some_and(|e| e.spec.action == flat::CONTINUOUS_ACTION);
    let spec = if continuous {
        flat::spec_continuous(cfg.step_s)
    } else {
        flat::spec(six, cfg.step_s)
    };
    let net = pol.network(name, &spec)?.clone();
    let t0 = Instant::now();
    let seeds: Vec<u64> = (0..a.episodes as u64)
        .map(|k| a.seed.wrapping_add(k))
        .collect();
    let outs = par_seeds(&seeds, |sd| {
        flat_episode(&net, (six, continuous), &cfg, rta, sd)
    })?
    .into_iter()
    .collect::<Result<Vec<_>, _>>()?;
    write_per_episode(a.per_episode.as_deref(), &outs)?;
    let n = outs.len() as f64;
    let cov: Vec<f64> = outs.iter().map(|o| o.coverage).collect();
    let dv: Vec<f64> = outs.iter().map(|o| o.delta_v_mps).collect();
    let t95: Vec<f64> = outs.iter().filter_map(|o| o.time_to_95_s).collect();
    let crashes = outs.iter().filter(|o| o.crash).count();
    let oob = outs.iter().filter(|o| o.out_of_bounds).count();
    let v = json!({
        "task": a.task.as_str(), "controller": "flat", "policy": pol.manifest.name, "agents": 1,
        "tumble": format!("{:?}", cfg.tumble), "episodes": outs.len(), "seed": a.seed, "rta": rta.unwrap_or("off"),
        "success_rate": outs.iter().filter(|o| o.success).count() as f64 / n,
        "coverage_mean": cov.iter().sum::<f64>() / n,
        "coverage_iqm": iqm(&cov),
        "delta_v_mean_mps": dv.iter().sum::<f64>() / n,
        "delta_v_p90_mps": percentile(&dv, 90.0),
        "time_to_95_s": (!t95.is_empty()).then(|| percentile(&t95, 50.0)),
        "crashes": crashes, "crash_radius_entries": crashes, "collisions": 0, // one deputy; a crash is ‖r‖ < 15 m
        "out_of_bounds": oob, "violations": crashes + oob, "ok": crashes + oob == 0,
        "rate_limit_exceedances": outs.iter().map(|o| o.rate_exceedances as u64).sum::<u64>(),
        "rta_interventions_mean": outs.iter().map(|o| o.interventions as f64).sum::<f64>() / n,
        "wall_s": t0.elapsed().as_secs_f64(),
    });
    if let Some(prov) = &a.write_metrics {
        pol.set_metric(a.task.as_str(), crate::store::stamped(&v, prov))?;
    }
    let human = format!(
            "flat policy {} × {} episodes of {} (chief {:?}, RTA {}): success {:.1} %, coverage mean {:.2} % (IQM {:.2} %), \
Δv mean {:.3} m/s (p90 {:.3}), time to 95 % {}, crashes {crashes}, out of bounds {oob}{}",
            pol.manifest.name, outs.len(), a.task.as_str(), cfg.tumble, rta.unwrap_or("off"),
            100.0 * v["success_rate"].as_f64().unwrap_or(f64::NAN),
            100.0 * v["coverage_mean"].as_f64().unwrap_or(f64::NAN),
            100.0 * v["coverage_iqm"].as_f64().unwrap_or(f64::NAN),
            v["delta_v_mean_mps"].as_f64().unwrap_or(f64::NAN),
            v["delta_v_p90_mps"].as_f64().unwrap_or(f64::NAN),
            v["time_to_95_s"].as_f64().map(|t| format!("{t:.0} s")).unwrap_or_else(|| "never".into()),
            if six { format!(", steps above 2°/s {}", v["rate_limit_exceedances"]) } else { String::new() },
        );
    Ok(EvalReport { value: v, human })
}

/// The flat inspection tasks' settings: the reference task, chief tumbling as asked.
pub fn flat_config(tumble: Option<TumbleMode>) -> InspectionConfig {
    let mut cfg = InspectionConfig::default();
    if let Some(t) = tumble {
        cfg.tumble = t;
    }
    cfg
}

/// `halo eval --task docking`: greedy episodes of a docking policy.
fn eval_docking(a: &EvalRequest) -> Result<EvalReport, LearnError> {
    use crate::docking::{docking_episode, docking_spec, DockingConfig, DockingOutcome};
    let name = a.policy.as_deref().unwrap_or("docking");
    let pol = Policy::open(name)?;
    let net = pol.network("docking", &docking_spec())?.clone();
    let cfg = DockingConfig {
        rta: match a.rta.as_deref() {
            Some("off") => None,
            Some(s) => Some(s.to_string()),
            None => Some("docking".into()),
        },
        ..DockingConfig::default()
    };
    let t0 = Instant::now();
    let seeds: Vec<u64> = (0..a.episodes as u64)
        .map(|k| a.seed.wrapping_add(k))
        .collect();
    let results = par_seeds(&seeds, |sd| docking_episode(&net, sd, &cfg))?;
    let mut outs = Vec::new();
    for r in results {
        outs.push(r?);
    }
    write_per_episode(a.per_episode.as_deref(), &outs)?;
    let n = outs.len() as f64;
    let dv: Vec<f64> = outs.iter().map(|o| o.delta_v_mps).collect();
    let docked: Vec<f64> = outs
        .iter()
        .filter(|o| o.outcome == DockingOutcome::Docked)
        .map(|o| o.t_s)
        .collect();
    let v = json!({
        "task": "docking", "policy": pol.manifest.name, "episodes": outs.len(), "seed": a.seed,
        "rta": cfg.rta,
        "success_rate": docked.len() as f64 / n,
        "crashes": outs.iter().filter(|o| o.outcome == DockingOutcome::Crash).count(),
        "out_of_bounds": outs.iter().filter(|o| o.outcome == DockingOutcome::OutOfBounds).count(),
        "timeouts": outs.iter().filter(|o| o.outcome == DockingOutcome::Timeout).count(),
        "delta_v_mean_mps": dv.iter().sum::<f64>() / n,
        "delta_v_p90_mps": percentile(&dv, 90.0),
        "delta_v_max_mps": dv.iter().copied().fold(0.0, f64::max),
        "time_to_dock_median_s": (!docked.is_empty()).then(|| percentile(&docked, 50.0)),
        "violations": outs.iter().map(|o| o.violations as u64).sum::<u64>(),
        "ok": outs.iter().all(|o| o.violations == 0 && o.outcome != DockingOutcome::Crash),
        "initial_excess_steps": outs.iter().map(|o| o.initial_excess_steps as u64).sum::<u64>(),
        "max_violation_mps": outs.iter().map(|o| o.max_violation_mps).fold(0.0, f64::max),
        "rta_interventions_mean": outs.iter().map(|o| o.interventions as f64).sum::<f64>() / n,
        "coverage_mean": null, "coverage_iqm": null, "time_to_95_s": null,
        "wall_s": t0.elapsed().as_secs_f64(),
    });
    if let Some(prov) = &a.write_metrics {
        let mut pol = pol;
        pol.set_metric("docking", crate::store::stamped(&v, prov))?;
    }
    let human = format!(
            "policy {} × {} docking episodes: success {:.1} %, crashes {}, Δv mean {:.3} m/s (p90 {:.3}), time to dock (median) {}, speed-limit violations {}",
            name, outs.len(), 100.0 * docked.len() as f64 / n, v["crashes"], v["delta_v_mean_mps"].as_f64().unwrap_or(f64::NAN),
            v["delta_v_p90_mps"].as_f64().unwrap_or(f64::NAN),
            v["time_to_dock_median_s"].as_f64().map(|t| format!("{t:.0} s")).unwrap_or_else(|| "–".into()),
            v["violations"],
        );
    Ok(EvalReport { value: v, human })
}

/// `halo eval --task waypoint`: a policy's NNCS on held-out waypoint
/// episodes, against the hand-written quantised CW law.
fn eval_waypoint_task(a: &EvalRequest) -> Result<EvalReport, LearnError> {
    let name = a.policy.as_deref().unwrap_or("balanced");
    let mut pol = Policy::open(name)?;
    let net = pol.network("nncs", &nncs_spec())?.clone();
    let obj = pol
        .manifest
        .training
        .get("nncs")
        .and_then(|t| t.get("objective"))
        .and_then(|o| serde_json::from_value::<Objective>(o.clone()).ok())
        .or_else(|| Objective::preset("balanced"))
        .ok_or_else(|| LearnError::Invalid("no objective".into()))?;
    let episodes = a.episodes.min(100_000) as u32;
    let mut ws = Workspace::default();
    let heads = NNCS_HEADS;
    let learned = eval_waypoint(&obj.nncs, episodes, |o| {
        nncs_thrust(
            greedy_action(net.forward(o, &mut ws), &heads),
            halo_physics::constants::THRUST_MAX_N,
        )
    })?;
    let hand = eval_waypoint(&obj.nncs, episodes, quantised_cw)?;
    let v = json!({"task": "waypoint", "policy": pol.manifest.name, "episodes": episodes,
        "learned": learned, "quantised_cw": hand});
    if let Some(prov) = &a.write_metrics {
        pol.set_metric("waypoint", crate::store::stamped(&v, prov))?;
    }
    let human = serde_json::to_string_pretty(&v)?;
    Ok(EvalReport { value: v, human })
}

/// Evaluate what `a` names; `progress` sees one unit per mission.
pub fn evaluate(a: &EvalRequest, progress: &dyn Progress) -> Result<EvalReport, LearnError> {
    ensure(a.episodes >= 1, || "--episodes must be ≥ 1".into())?;
    if a.task == Task::Docking {
        return eval_docking(a);
    }
    if a.task == Task::Waypoint {
        ensure(a.per_episode.is_none(), || {
            "--per-episode is for the mission tasks; --task waypoint reports per hop".into()
        })?;
        return eval_waypoint_task(a);
    }
    let given = match a.policy.as_deref().map(Policy::open).transpose()? {
        Some(pol) if matches!(pol.manifest.task.as_str(), "inspection" | "inspection-6dof") => {
            let flat_task = pol.manifest.task.as_str();
            ensure(flat_task == a.task.as_str(), || {
                format!(
                    "policy {} is a flat {flat_task} policy: evaluate it with --task {flat_task}",
                    pol.manifest.name
                )
            })?;
            return eval_flat(a, pol);
        }
        given => given,
    };
    let mut base = a.scenario.clone().unwrap_or_default();
    if let Some(set) = &a.rta {
        base.rta.set = set.clone();
    }
    if a.until == Until::Time {
        base.mission.end_on_coverage = false;
    }
    let (kind, pol) = match (given, a.controller) {
        (Some(_), Some(c)) if c != ControllerKind::Nncs => {
            return Err(LearnError::Invalid(format!(
                "--policy goes with the nncs controller, not --controller {c}"
            )))
        }
        (Some(pol), _) => (ControllerKind::Nncs, Some(pol)),
        (None, Some(ControllerKind::Nncs)) => (
            ControllerKind::Nncs,
            Some(Policy::open(&base.agents.policy)?),
        ),
        (None, Some(c)) => (c, None),
        (None, None) => {
            return Err(LearnError::Invalid(
                "say what to evaluate: --policy NAME, or --controller baseline|nmt|none".into(),
            ))
        }
    };
    let nets = pol
        .as_ref()
        .map(Nets::from_policy)
        .transpose()?
        .map(PolicySet::from);
    base.agents.controller = kind;
    let scs: Vec<Scenario> = (0..a.episodes as u64)
        .map(|k| {
            a.task
                .scenario(&base, a.seed.wrapping_add(k), a.agents, a.tumble)
        })
        .collect();
    if let Some(sc) = scs.first() {
        sc.validate()?;
    }
    progress.start("eval", a.episodes as u64);
    let t0 = Instant::now();
    let outs = run_episodes(scs.clone(), nets.as_ref(), progress)?;
    progress.finish();
    write_per_episode(a.per_episode.as_deref(), &outs)?;
    let summary = summarize(
        a.task,
        &scs[0],
        nets.as_ref().map(|n| n.name().to_string()),
        &outs,
    );
    let mut v = serde_json::to_value(&summary)?;
    if let Some(o) = v.as_object_mut() {
        o.insert("seed".into(), json!(a.seed));
        o.insert("wall_s".into(), json!(t0.elapsed().as_secs_f64()));
    }
    if let Some(prov) = &a.write_metrics {
        let mut pol =
            pol.ok_or_else(|| LearnError::Invalid("--write-metrics needs --policy".into()))?;
        pol.set_metric(a.task.as_str(), crate::store::stamped(&v, prov))?;
    }
    let secs = |t: Option<f64>| {
        t.map(|t| format!("{t:.0} s"))
            .unwrap_or_else(|| "never".into())
    };
    let mps = |d: Option<f64>| {
        d.map(|d| format!("{d:.3} m/s"))
            .unwrap_or_else(|| "–".into())
    };
    let at: Vec<String> = summary
        .coverage_at
        .iter()
        .map(|(t, c, n)| match c {
            Some(c) => format!("{:.0} % at {t:.0} s ({n})", 100.0 * c),
            None => format!("– at {t:.0} s"),
        })
        .collect();
    // Stopping at the target, every controller that reaches it scores the
    // target: the coverage is then not a figure of merit, and says so.
    let coverage = match summary.until {
        Until::Coverage => format!(
            "coverage mean {:.2} % (each episode stops at the {:.0} % target)",
            100.0 * summary.coverage_mean,
            100.0 * scs[0].mission.coverage_target
        ),
        Until::Time => format!(
            "coverage at the end mean {:.2} % (IQM {:.2} %)",
            100.0 * summary.coverage_mean,
            100.0 * summary.coverage_iqm
        ),
    };
    let human = format!(
        "{} × {} episodes of {} ({} deputies, chief {}): success {:.1} %, {coverage}, \
fleet Δv mean {:.3} m/s (p90 {:.3}; {:.3} per deputy), time to 95 % {} (Δv {}), to 99 % {} (Δv {}), coverage {}, \
crashes {} ({} crash-radius entries, {} collisions), hard violations (true state) {}, RTA interventions {:.0}/deputy",
        nets.as_ref().map(|n| format!("policy {}", n.name())).unwrap_or_else(|| format!("controller {kind}")),
        summary.episodes,
        summary.task,
        summary.agents,
        summary.tumble,
        100.0 * summary.success_rate,
        summary.delta_v_mean_mps,
        summary.delta_v_p90_mps,
        summary.delta_v_per_deputy_mean_mps,
        secs(summary.time_to_95_s),
        mps(summary.delta_v_to_95_mps),
        secs(summary.time_to_99_s),
        mps(summary.delta_v_to_99_mps),
        at.join(", "),
        summary.crashes,
        summary.crash_radius_entries,
        summary.collisions,
        summary.violations,
        summary.rta_interventions_mean,
    );
    Ok(EvalReport { value: v, human })
}
