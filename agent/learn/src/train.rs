//! Training and evaluation of hierarchical policy sets, in process (no
//! zenoh), on the dynamics server's own world and the deputies' own flight
//! software (RTA included).
//!
//! * [`Objective`]: the reward weighting of a policy set (`balanced`,
//!   `fuel-saver`, `fast`), for both levels.
//! * [`train_nncs`]: PPO on the `waypoint` task with the RTA in the loop.
//! * [`planner_episode`] + [`Dqn`]: DQN on full inspection missions, the
//!   trained NNCS flying every hop.
//! * [`evaluate`]: seeded episodes of a task with any controller, and the
//!   metrics `halo eval` prints.

use crate::dqn::{Dqn, Transition};
use crate::mlp::Mlp;
use crate::ppo::{Ppo, PpoConfig, PpoProgress};
use crate::waypoint::{WaypointConfig, WaypointEnv};
use halo_flight::controller::Controller;
use halo_flight::policy::nncs::{NNCS_HEADS, NNCS_OBS_LEN};
use halo_flight::policy::planner::{Nets, PlannerDecision};
use halo_flight::software::{FlightSoftware, SetupError};
use halo_mission::{InProcessRun, Mission};
use halo_physics::chief::TumbleMode;
use halo_physics::inspection::CameraPointing;
use halo_proto::{ControllerKind, DeputyId};
use halo_world::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Reward weights of the planner (see [`crate::planner`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerReward {
    pub points_weight: f64,
    pub dv_weight: f64,
    pub time_weight: f64,
    pub rta_weight: f64,
    /// Per entry into the 15 m inspection crash radius.
    pub crash_weight: f64,
    pub success_bonus: f64,
}

/// A policy set's objective: how both levels trade coverage, Δv and time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    pub name: String,
    pub nncs: WaypointConfig,
    pub planner: PlannerReward,
}

pub const OBJECTIVES: [&str; 3] = ["balanced", "fuel-saver", "fast"];

impl Objective {
    /// The preset weighting `name` (one of [`OBJECTIVES`]).
    pub fn preset(name: &str) -> Option<Objective> {
        let (nncs_dv, dv, time) = match name {
            "balanced" => (0.5, 0.5, 0.01),
            "fuel-saver" => (1.0, 2.0, 0.003),
            "fast" => (0.3, 0.1, 0.05),
            _ => return None,
        };
        Some(Objective {
            name: name.into(),
            nncs: WaypointConfig {
                dv_weight: nncs_dv,
                ..WaypointConfig::default()
            },
            planner: PlannerReward {
                points_weight: 0.01,
                dv_weight: dv,
                time_weight: time,
                rta_weight: 0.05,
                crash_weight: 1.0,
                success_bonus: 1.0,
            },
        })
    }
}

/// PPO settings of the NNCS.
pub fn nncs_ppo_config(seed: u64) -> PpoConfig {
    PpoConfig {
        hidden: vec![64, 64],
        n_steps: 2048,
        minibatch: 256,
        epochs: 4,
        gamma: 0.995,
        lr: 1e-3,
        seed,
        ..PpoConfig::default()
    }
}

/// PPO settings of the flat inspection policies ([`crate::flat`]):
/// the NNCS's, discounted per 10 s policy step.
pub fn flat_ppo_config(seed: u64) -> PpoConfig {
    PpoConfig {
        gamma: 0.99,
        lr: 3e-4,
        ..nncs_ppo_config(seed)
    }
}

/// A fresh NNCS learner.
pub fn new_nncs(seed: u64) -> Ppo {
    Ppo::new(NNCS_OBS_LEN, &NNCS_HEADS, nncs_ppo_config(seed))
}

/// Train (or resume) the NNCS on the `waypoint` task.
pub fn train_nncs(
    ppo: &mut Ppo,
    obj: &Objective,
    total_steps: u64,
    progress: impl FnMut(&Ppo, PpoProgress),
) -> Result<(), halo_rta::RtaError> {
    let mut env = WaypointEnv::new(obj.nncs.clone())?;
    ppo.train(&mut env, total_steps, progress);
    Ok(())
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

/// Fly one mission with the learned planner exploring ε-greedily; returns
/// its DQN transitions (per deputy, one per decision) and the run.
pub fn planner_episode(
    sc: &Scenario,
    nets: &Nets,
    epsilon: f64,
    reward: &PlannerReward,
) -> Result<(Vec<Transition>, InProcessRun), SetupError> {
    let mut m = Mission::new(sc, |id| {
        let c = Controller::with_planner(
            ControllerKind::Nncs,
            sc,
            Some(nets),
            epsilon,
            sc.mission.seed.wrapping_mul(31).wrapping_add(id.0 as u64),
            true,
        )?;
        FlightSoftware::with_controller(id, c, Some(nets.clone()), sc)
    })?;
    let points = sc.inspection.points as f64;
    let snapshot = |m: &Mission, id: DeputyId, f: &FlightSoftware| -> (u32, f64, u64, u32) {
        let d = m.world().deputy(id);
        (
            (f.knowledge.coverage() * points).round() as u32,
            d.map(|d| d.delta_v_mps).unwrap_or_default(),
            f.stats.interventions,
            d.map(|d| d.keep_out_entries).unwrap_or_default(),
        )
    };
    let mut seen_len = vec![0usize; sc.agents.count as usize + 1];
    let ids: Vec<DeputyId> = m.crew.keys().copied().collect();
    while !m.done() {
        m.step()?;
        for &id in &ids {
            let k = id.0 as usize;
            // Snapshot only at the ticks where this deputy's planner decided.
            let logged = m
                .crew
                .get_mut(&id)
                .and_then(|f| f.controller.guidance_mut())
                .and_then(|g| g.planner_log_mut())
                .map_or(0, |log| log.len());
            if logged <= seen_len[k] {
                continue;
            }
            let Some(snap) = m.crew.get(&id).map(|f| snapshot(&m, id, f)) else {
                continue;
            };
            if let Some(log) = m
                .crew
                .get_mut(&id)
                .and_then(|f| f.controller.guidance_mut())
                .and_then(|g| g.planner_log_mut())
            {
                for d in log.iter_mut().skip(seen_len[k]) {
                    (
                        d.known_points,
                        d.delta_v_mps,
                        d.interventions,
                        d.keep_out_entries,
                    ) = snap;
                }
            }
            seen_len[k] = logged;
        }
    }
    let success = m.world().coverage_fraction() >= sc.mission.coverage_target;
    let end_t = m.world().t_s;
    let mut finals = Vec::new();
    let mut logs: Vec<Vec<PlannerDecision>> = Vec::new();
    for &id in &ids {
        let snap = match m.crew.get(&id) {
            Some(f) => snapshot(&m, id, f),
            None => continue,
        };
        finals.push(snap);
        let log = m
            .crew
            .get_mut(&id)
            .and_then(|f| f.controller.guidance_mut())
            .and_then(|g| g.planner_log_mut())
            .map(std::mem::take)
            .unwrap_or_default();
        logs.push(log);
    }
    let f = halo_flight::policy::planner::PLANNER_FEAT_LEN;
    let mut out = Vec::new();
    for (log, fin) in logs.iter().zip(&finals) {
        for (k, d) in log.iter().enumerate() {
            let (next_pts, next_dv, next_int, next_crash, next_t, next) = match log.get(k + 1) {
                Some(n) => (
                    n.known_points,
                    n.delta_v_mps,
                    n.interventions,
                    n.keep_out_entries,
                    n.t_s,
                    Some(n),
                ),
                None => (fin.0, fin.1, fin.2, fin.3, end_t, None),
            };
            let mut r = reward.points_weight * next_pts.saturating_sub(d.known_points) as f64
                - reward.dv_weight * (next_dv - d.delta_v_mps).max(0.0)
                - reward.time_weight * (next_t - d.t_s) / 600.0
                - reward.rta_weight * next_int.saturating_sub(d.interventions) as f64 / 100.0
                - reward.crash_weight * next_crash.saturating_sub(d.keep_out_entries) as f64;
            let done = next.is_none();
            if done && success {
                r += reward.success_bonus;
            }
            let c = d.chosen;
            out.push(Transition {
                feat: d.candidates[c * f..(c + 1) * f].to_vec(),
                reward: r,
                done,
                next: next.map(|n| n.candidates.clone()).unwrap_or_default(),
            });
        }
    }
    Ok((out, m.finish()))
}

/// A fresh planner learner.
pub fn new_planner(seed: u64) -> Dqn {
    Dqn::new(
        halo_flight::policy::planner::PLANNER_FEAT_LEN,
        crate::dqn::DqnConfig {
            seed,
            ..Default::default()
        },
    )
}

/// Nets of a policy being trained.
pub fn nets(name: &str, planner: &Mlp, nncs: &Mlp, hop_times_s: &[f64]) -> Nets {
    Nets {
        name: name.into(),
        planner: Arc::new(planner.clone()),
        nncs: Arc::new(nncs.clone()),
        hop_times_s: hop_times_s.to_vec(),
    }
}

/// Per-episode outcome.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeOutcome {
    pub seed: u64,
    pub success: bool,
    pub coverage: f64,
    pub delta_v_mps: f64,
    pub time_to_95_s: Option<f64>,
    pub crashes: u32,
    pub violations: u64,
    pub rta_interventions: f64,
    pub sim_time_s: f64,
}

/// Fly one evaluation episode.
pub fn episode(sc: &Scenario, nets: Option<&Nets>) -> Result<EpisodeOutcome, SetupError> {
    let mut m = Mission::with_nets(sc, nets)?;
    while !m.done() {
        m.step()?;
    }
    let violations: u64 = m.crew.values().map(|f| f.hard_violations()).sum();
    let run = m.finish();
    let k = run.agents.len().max(1) as f64;
    Ok(EpisodeOutcome {
        seed: sc.mission.seed,
        success: run.coverage_fraction >= sc.mission.coverage_target && run.collisions == 0,
        coverage: run.coverage_fraction,
        delta_v_mps: run.agents.iter().map(|a| a.delta_v_mps).sum(),
        time_to_95_s: run.time_to_95_s,
        // A crash: a collision, or entering the 15 m inspection crash radius.
        crashes: run.collisions + run.agents.iter().map(|a| a.keep_out_entries).sum::<u32>(),
        violations,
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
    /// Median over episodes that reached 95 % (null if none did).
    pub time_to_95_s: Option<f64>,
    pub crashes: u32,
    pub violations: u64,
    pub rta_interventions_mean: f64,
}

/// Interquartile mean: the mean of the middle 50 % (Agarwal et al. 2021).
pub fn iqm(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    let (lo, hi) = (n / 4, n - n / 4);
    let mid = &v[lo..hi.max(lo + 1)];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// Nearest-rank percentile, p in [0, 100].
pub fn percentile(xs: &[f64], p: f64) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((p / 100.0) * v.len() as f64).ceil() as usize;
    v[k.clamp(1, v.len()) - 1]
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
    let t95: Vec<f64> = outs.iter().filter_map(|o| o.time_to_95_s).collect();
    EvalSummary {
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
        time_to_95_s: (!t95.is_empty()).then(|| percentile(&t95, 50.0)),
        crashes: outs.iter().map(|o| o.crashes).sum(),
        violations: outs.iter().map(|o| o.violations).sum(),
        rta_interventions_mean: outs.iter().map(|o| o.rta_interventions).sum::<f64>() / n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_and_percentile_match_hand_computed_values() {
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0];
        // Middle 50 %: 2, 3, 4, 5.
        assert_eq!(iqm(&xs), 3.5);
        assert_eq!(percentile(&xs, 90.0), 100.0);
        assert_eq!(percentile(&xs, 50.0), 3.0);
        assert_eq!(iqm(&[0.7]), 0.7);
    }

    #[test]
    fn objectives_differ_in_their_weights() {
        let b = Objective::preset("balanced").unwrap();
        let f = Objective::preset("fuel-saver").unwrap();
        let q = Objective::preset("fast").unwrap();
        assert!(
            f.planner.dv_weight > b.planner.dv_weight && b.planner.dv_weight > q.planner.dv_weight
        );
        assert!(q.planner.time_weight > b.planner.time_weight);
        assert!(Objective::preset("nope").is_none());
    }
}
