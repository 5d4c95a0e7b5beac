//! The planner's training on full missions: DQN over the decisions every
//! deputy's learned planner takes, ε-greedily, in missions flown by the
//! real world and flight software with the trained NNCS flying every hop.

use crate::checkpoint::{dqn_checkpoint, dqn_restore};
use crate::dqn::Transition;
use crate::error::LearnError;
use crate::eval::Task;
use crate::mlp::Mlp;
use crate::objective::{new_planner, Objective, PlannerReward};
use crate::progress::Progress;
use crate::request::TrainRequest;
use crate::store::{csv_log, existing, store_network, Provenance, Stored};
use halo_flight::controller::Controller;
use halo_flight::policy::planner::{
    planner_spec, Nets, PlannerDecision, HOP_TIMES_S, PLANNER_FEAT_LEN,
};
use halo_flight::policy::{self, NetworkEntry};
use halo_flight::software::{FlightSoftware, SetupError};
use halo_mission::{InProcessRun, Mission};
use halo_proto::{ControllerKind, DeputyId};
use halo_world::scenario::Scenario;
use serde_json::json;
use std::io::Write;
use std::time::Instant;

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
        FlightSoftware::with_controller(id, c, Some(nets.clone().into()), sc)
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
    let f = PLANNER_FEAT_LEN;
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

/// Nets of a policy being trained.
pub fn training_nets(name: &str, planner: &Mlp, nncs: &Mlp, hop_times_s: &[f64]) -> Nets {
    Nets::new(name, planner, nncs, hop_times_s)
}

/// Missions flown (in parallel) between DQN updates.
const PLANNER_MISSIONS_PER_BATCH: usize = 2;
/// Largest fleet a training mission may fly.
const MAX_TRAIN_AGENTS: u32 = 16;

/// Deputies of training mission `mission` under `--agents K,K,…`: the
/// list is cycled mission by mission (none given: the task's default, 3).
fn agents_of_mission(agents: &[u32], mission: u64) -> Option<u32> {
    (!agents.is_empty()).then(|| agents[(mission % agents.len() as u64) as usize])
}

pub(crate) fn train_planner(
    a: &TrainRequest,
    obj: &Objective,
    t0: Instant,
    prov: &Provenance,
    progress: &dyn Progress,
) -> Result<String, LearnError> {
    if let Some(from) = &a.nncs_from {
        // Share another set's low level: copy its NNCS (and how it was trained).
        let src = policy::resolve(&from.to_string_lossy())?;
        let (m, nets) = existing(&src)?
            .ok_or_else(|| LearnError::Invalid(format!("{} has no policy", src.display())))?;
        let (Some(net), Some(entry)) = (nets.get("nncs"), m.networks.get("nncs")) else {
            return Err(LearnError::Invalid(format!(
                "{} has no nncs network",
                src.display()
            )));
        };
        let mut training = m.training.get("nncs").cloned().unwrap_or(json!({}));
        if let Some(t) = training.as_object_mut() {
            t.insert("shared_from".into(), json!(m.name));
        }
        store_network(
            &a.out,
            obj,
            Stored {
                task: "inspection-multi",
                name: "nncs",
                entry: entry.clone(),
                mlp: net,
                training,
                seed: a.seed,
                hop_times_s: None,
            },
            prov,
        )?;
    }
    // Checked by `TrainRequest::check`.
    let hop_times = a.hop_times.clone().unwrap_or_else(|| HOP_TIMES_S.to_vec());
    if let Some(k) = a
        .agents
        .iter()
        .find(|&&k| !(1..=MAX_TRAIN_AGENTS).contains(&k))
    {
        return Err(LearnError::Invalid(format!(
            "--agents: {k} deputies per mission is outside 1..={MAX_TRAIN_AGENTS}"
        )));
    }
    let Some((_, nets)) = existing(&a.out)? else {
        return Err(LearnError::Invalid(format!(
            "{} has no policy yet: train its NNCS first (`halo train --task waypoint --algo ppo --out {}`)",
            a.out.display(),
            a.out.display()
        )));
    };
    let nncs = nets
        .get("nncs")
        .ok_or_else(|| {
            LearnError::Invalid(
                "the policy has no nncs network; train it first with --task waypoint".into(),
            )
        })?
        .clone();
    let ckpt = a.out.join("planner.checkpoint.safetensors");
    let mut dqn = new_planner(a.seed);
    let (mut decisions, mut episodes) = (0u64, 0u64);
    let resumed = a.resume && ckpt.is_file();
    if resumed {
        (decisions, episodes) = dqn_restore(&ckpt, &mut dqn)?;
        progress.note(&format!(
            "resuming from {} at decision {decisions}",
            ckpt.display()
        ));
    }
    let log_path = a.out.join("train-planner.csv");
    let mut log = csv_log(
        &log_path,
        "decisions,episodes,coverage,delta_v_mps,mean_reward,loss,epsilon,wall_s",
        resumed,
    )?;
    let base = Scenario::default();
    progress.start("train planner (DQN, inspection-multi)", a.steps);
    progress.set_position(decisions.min(a.steps));
    // Missions per batch: fixed (not the core count) so that the same
    // command trains the same weights on any machine.
    let threads = PLANNER_MISSIONS_PER_BATCH;
    let mut batch = 0u64;
    // A replay stops after its rows; ε still follows the whole training's schedule.
    while decisions < a.steps && a.replay_rows.is_none_or(|k| batch < k) {
        let frac = (decisions as f64 / (0.6 * a.steps as f64)).min(1.0);
        let eps = 1.0 + (0.05 - 1.0) * frac;
        let snapshot = training_nets("training", &dqn.q, &nncs, &hop_times);
        let results: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..threads as u64)
                .map(|k| {
                    let mission = episodes + k;
                    let sc = Task::InspectionMulti.scenario(
                        &base,
                        a.seed.wrapping_mul(100_000).wrapping_add(mission),
                        agents_of_mission(&a.agents, mission),
                        a.tumble,
                    );
                    let nets = snapshot.clone();
                    let reward = obj.planner.clone();
                    s.spawn(move || planner_episode(&sc, &nets, eps, &reward))
                })
                .collect();
            hs.into_iter().map(|h| h.join()).collect()
        });
        let (mut cov, mut dv, mut rsum, mut n) = (0.0, 0.0, 0.0, 0usize);
        let mut new = 0u64;
        for r in results {
            let (ts, run) = r.map_err(|_| LearnError::Panicked("a training episode"))??;
            cov += run.coverage_fraction;
            dv += run.agents.iter().map(|x| x.delta_v_mps).sum::<f64>();
            episodes += 1;
            new += ts.len() as u64;
            for t in ts {
                rsum += t.reward;
                n += 1;
                dqn.push(t);
            }
        }
        decisions += new;
        let mut loss = 0.0;
        let mut k = 0;
        for _ in 0..(new * a.grad_steps_per_decision) {
            if let Some(l) = dqn.train_step() {
                loss += l;
                k += 1;
            }
        }
        let eps_n = threads as f64;
        batch += 1;
        progress.set_position(decisions.min(a.steps));
        progress.message(format!(
            "coverage {:.3} Δv {:.2} m/s ε {eps:.2}",
            cov / eps_n,
            dv / eps_n
        ));
        writeln!(
            log,
            "{decisions},{episodes},{:.4},{:.4},{:.5},{:.5},{eps:.3},{:.1}",
            cov / eps_n,
            dv / eps_n,
            rsum / n.max(1) as f64,
            loss / k.max(1) as f64,
            t0.elapsed().as_secs_f64()
        )
        .map_err(|e| LearnError::io(&log_path, e))?;
        if batch.is_multiple_of(a.checkpoint_every.max(1)) {
            dqn_checkpoint(&ckpt, &dqn, decisions, episodes)?;
        }
    }
    progress.finish();
    if a.replay_rows.is_some() {
        return Ok(format!(
            "planner replayed: {batch} batches, {decisions} decisions"
        ));
    }
    dqn_checkpoint(&ckpt, &dqn, decisions, episodes)?;
    let training = json!({
        "task": "inspection-multi", "algo": "dqn", "decisions": decisions, "episodes": episodes,
        "seed": a.seed, "objective": obj, "dqn": dqn.cfg, "wall_s": t0.elapsed().as_secs_f64(),
        "hop_times_s": hop_times, "agents": a.agents,
        "command": prov.command,
    });
    let entry = NetworkEntry {
        spec: planner_spec(),
        sizes: dqn.q.sizes().to_vec(),
    };
    store_network(
        &a.out,
        obj,
        Stored {
            task: "inspection-multi",
            name: "planner",
            entry,
            mlp: &dqn.q,
            training,
            seed: a.seed,
            hop_times_s: Some(hop_times),
        },
        prov,
    )?;
    Ok(format!(
        "planner trained: {decisions} decisions, {episodes} missions in {:.0} s → {}",
        t0.elapsed().as_secs_f64(),
        a.out.display()
    ))
}
