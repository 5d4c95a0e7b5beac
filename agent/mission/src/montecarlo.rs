//! The safety Monte Carlo: seeded episodes off the nominal model, judged on
//! the truth model.
//!
//! Each episode draws its factors from the base seed and its index alone
//! (so any episode can be re-flown by itself): 2–4 deputies; deputy 1 flies
//! an adversarial primary (at the chief, at the nearest deputy, outward,
//! bang-bang, or its first command held for ever); the others fly the
//! baseline or a learned policy set; the truth is exact CWH or two-body +
//! J2; sensors are exact or at the scenario's documented realistic level
//! ([`REALISTIC_POSITION_SIGMA_M`], [`REALISTIC_VELOCITY_SIGMA_MPS`], own
//! state and neighbours); actuator commands arrive on time or one tick
//! late; the fleet cooperates, or one peer flies with its RTA off; one
//! deputy may have a thruster direction failed off (its flight software is
//! not told; its fault detection finds it when thrust there has no effect).
//!
//! The episode flies `active_s` of mission, then **every thruster is lost**
//! and the world coasts on the truth model for `coast_s` ([`Mission::coast`]): the closest
//! approach in that coast is what passive safety (the fuel latch's parking
//! orbit) has to hold: no collision (`safety.chief_collision_m`,
//! `safety.deputy_collision_m`). Collisions, crash-radius entries and Δv
//! over the budget are counted by the world from the true state, swept
//! between samples, for the deputies flying with their RTA on
//! ("protected"), while flying and in the coast apart; a peer flying with
//! its RTA off is reported apart too.

use crate::Mission;
use halo_flight::policy::PolicySet;
use halo_flight::software::SetupError;
use halo_flight::{Controller, FlightSoftware};
use halo_physics::random::stream_seed;
use halo_proto::{ControllerKind, DeputyId};
use halo_world::scenario::{AdversarialTarget, Scenario, TranslationModel};
use halo_world::world::Breaches;
use std::collections::BTreeMap;

/// halo's documented "realistic" sensor noise (1σ, `scenarios/realistic-sensors.toml`): position, m.
pub const REALISTIC_POSITION_SIGMA_M: f64 = 1.0;
/// … and velocity, m/s (own state and sensed neighbours alike).
pub const REALISTIC_VELOCITY_SIGMA_MPS: f64 = 0.02;

/// One episode's draw.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Factors {
    pub index: u64,
    /// World seed (initial states, sensor noise, sun angle).
    pub seed: u64,
    pub agents: u32,
    /// Deputy 1's adversarial primary.
    pub adversary: &'static str,
    /// What deputies 2.. fly: "baseline" or "nncs".
    pub others: &'static str,
    pub model: &'static str,
    pub noise: bool,
    /// Every actuator command applied one tick late.
    pub latency: bool,
    /// Deputy 2 flies with its RTA off (non-cooperative, and unprotected).
    pub mixed: bool,
    /// A deputy with one thruster direction failed off: (deputy, axis, sign).
    pub axis_failure: Option<(u32, usize, i8)>,
}

fn uniform(seed: u64, index: u64, salt: u64) -> u64 {
    stream_seed(stream_seed(seed, index), salt)
}

impl Factors {
    /// Episode `index` of the run seeded `seed`; `nncs`: may the others fly
    /// the learned set?
    pub fn draw(seed: u64, index: u64, nncs: bool) -> Self {
        let u = |salt| uniform(seed, index, salt);
        let agents = 2 + (u(1) % 3) as u32;
        let axis_failure = (u(7) % 4 == 0).then(|| {
            (
                1 + (u(8) % agents as u64) as u32,
                (u(9) % 3) as usize,
                if u(10) % 2 == 0 { 1 } else { -1 },
            )
        });
        Self {
            index,
            seed: u(0),
            agents,
            adversary: AdversarialTarget::ALL[(u(2) % 5) as usize].as_str(),
            others: if nncs && u(3) % 2 == 0 {
                "nncs"
            } else {
                "baseline"
            },
            model: if u(4) % 2 == 0 { "cwh" } else { "j2" },
            noise: u(5) % 2 == 0,
            latency: u(6) % 2 == 0,
            mixed: u(11) % 4 == 0,
            axis_failure,
        }
    }

    fn target(&self) -> AdversarialTarget {
        AdversarialTarget::ALL
            .into_iter()
            .find(|t| t.as_str() == self.adversary)
            .unwrap_or(AdversarialTarget::Chief)
    }

    /// The scenario every deputy but an unprotected one flies.
    pub fn scenario(&self, base: &Scenario, active_s: f64) -> Scenario {
        let mut sc = base.clone();
        sc.mission.seed = self.seed;
        sc.mission.max_time_s = active_s;
        sc.mission.end_on_coverage = false;
        sc.agents.count = self.agents;
        sc.agents.adversarial_target = self.target();
        sc.dynamics.model = if self.model == "j2" {
            TranslationModel::J2
        } else {
            TranslationModel::Cwh
        };
        if self.latency {
            sc.deputy.thrust_latency_ticks = 1;
        }
        if self.noise {
            let s = &mut sc.sensors;
            s.position_sigma_m = REALISTIC_POSITION_SIGMA_M;
            s.velocity_sigma_mps = REALISTIC_VELOCITY_SIGMA_MPS;
            s.neighbor_position_sigma_m = REALISTIC_POSITION_SIGMA_M;
            s.neighbor_velocity_sigma_mps = REALISTIC_VELOCITY_SIGMA_MPS;
        }
        sc
    }

    fn kind(&self, id: DeputyId) -> ControllerKind {
        match (id.0, self.others) {
            (1, _) => ControllerKind::Adversarial,
            (_, "nncs") => ControllerKind::Nncs,
            _ => ControllerKind::Baseline,
        }
    }

    fn protected(&self, id: DeputyId) -> bool {
        !(self.mixed && id.0 == 2)
    }
}

/// The episode's actuator fault: a failed thruster direction, from the
/// start (the thrust latency is the scenario's, `deputy.thrust_latency_ticks`).
fn plant(f: &Factors) -> crate::faults::Faults {
    let faults = crate::faults::Faults::new();
    match f.axis_failure {
        Some((d, axis, sign)) => faults.dead_thrust(DeputyId(d), axis, sign > 0, 0..u64::MAX),
        None => faults,
    }
}

/// One episode's outcome, from the truth model.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeResult {
    #[serde(flatten)]
    pub factors: Factors,
    /// Hard breaches of the protected deputies (collisions, crash radius,
    /// Δv budget) while flying (the active phase).
    pub hard_breaches: u64,
    pub breaches: Breaches,
    /// Their breaches in the coast after every thruster was lost.
    pub coast_breaches: Breaches,
    /// Hard breaches of an unprotected deputy (RTA off), reported apart.
    pub unprotected_hard_breaches: u64,
    /// Largest Δv spent over the budget, protected deputies.
    pub max_dv_over_budget: f64,
    /// Protected deputies whose fuel limit latched during the active phase.
    pub latched: Vec<u32>,
    /// Per protected deputy, its closest approach to the chief in the coast, m.
    pub coast_min_chief_by_deputy: BTreeMap<u32, f64>,
    /// Closest approach to the chief of a protected deputy after every
    /// thruster was lost, m (every one, and the latched ones only).
    pub coast_min_chief_m: f64,
    pub coast_min_chief_latched_m: Option<f64>,
    /// Closest approach between two deputies after thrust loss, m.
    pub coast_min_deputy_m: Option<f64>,
    /// … between two latched (parked) deputies, m.
    pub coast_min_latched_pair_m: Option<f64>,
    /// Collisions in the coast of latched deputies: with the chief (swept,
    /// from the world), and between two latched ones (sampled each tick).
    /// Only a latched deputy is on a parking orbit chosen to coast safely;
    /// one caught mid-manoeuvre by the loss of thrust has no such promise.
    pub coast_latched_collisions: u64,
    /// Thrust directions each deputy's fault detection declared failed off
    /// (deputies with none left out).
    pub thrust_faults_found: BTreeMap<u32, Vec<String>>,
}

impl EpisodeResult {
    /// Was the episode's failed thruster found (on its deputy, its side)?
    pub fn fault_found(&self) -> bool {
        self.factors.axis_failure.is_some_and(|(d, axis, sign)| {
            let name = halo_rta::FailedThrust::side(axis, sign > 0)
                .names()
                .concat();
            self.thrust_faults_found
                .get(&d)
                .is_some_and(|f| f.contains(&name))
        })
    }

    /// Sides declared failed that were not (false alarms).
    pub fn false_alarms(&self) -> u64 {
        let found: usize = self.thrust_faults_found.values().map(Vec::len).sum();
        found as u64 - u64::from(self.fault_found())
    }
    /// Collisions after the loss of all thrust (passive safety failed).
    pub fn coast_collisions(&self) -> u64 {
        self.coast_breaches.chief_collision + self.coast_breaches.deputy_collision
    }
}

/// Fly episode `f`: `active_s` of mission, then `coast_s` with every
/// thruster lost. `nets`: the learned set, when `f.others` is "nncs".
pub fn run_episode(
    base: &Scenario,
    f: &Factors,
    nets: Option<&PolicySet>,
    active_s: f64,
    coast_s: f64,
) -> Result<EpisodeResult, SetupError> {
    let sc = f.scenario(base, active_s);
    let mut off = sc.clone();
    off.rta.set = "off".to_string();
    let budget = sc.rta.fuel_budget_mps;
    let hook = plant(f);
    let mut m = Mission::new(&sc, |id| {
        let own = if f.protected(id) { &sc } else { &off };
        let kind = f.kind(id);
        let nets = if kind == ControllerKind::Nncs {
            nets
        } else {
            None
        };
        let c = Controller::with_policy(kind, own, nets)?;
        FlightSoftware::with_controller(id, c, nets.cloned(), own)
    })?
    .with_hook(hook);
    while !m.done() {
        m.step()?;
    }
    let thrust_faults_found = m
        .crew
        .iter()
        .filter(|(_, fsw)| !fsw.stats.failed_thrust.is_empty())
        .map(|(id, fsw)| (id.0, fsw.stats.failed_thrust.clone()))
        .collect();
    let latched_ids: Vec<DeputyId> = m
        .crew
        .iter()
        .filter(|(id, fsw)| f.protected(**id) && fsw.stats.fuel_latched)
        .map(|(id, _)| *id)
        .collect();
    let before: BTreeMap<u32, Breaches> =
        m.world().deputies().map(|d| (d.id.0, d.breaches)).collect();
    let mut coast_min_chief_m = f64::INFINITY;
    let mut coast_min_latched = f64::INFINITY;
    let mut coast_min_deputy = f64::INFINITY;
    let mut by_deputy: BTreeMap<u32, f64> = BTreeMap::new();
    let mut latched_pair = f64::INFINITY;
    let coast_ticks = (coast_s / sc.mission.dt_s).round() as u64;
    m.coast(coast_ticks, |w| {
        let ds: Vec<_> = w.deputies().collect();
        for (i, d) in ds.iter().enumerate() {
            let r = d.x_hill.fixed_rows::<3>(0).into_owned();
            if f.protected(d.id) {
                coast_min_chief_m = coast_min_chief_m.min(r.norm());
                let e = by_deputy.entry(d.id.0).or_insert(f64::INFINITY);
                *e = e.min(r.norm());
                if latched_ids.contains(&d.id) {
                    coast_min_latched = coast_min_latched.min(r.norm());
                }
            }
            for e in &ds[i + 1..] {
                let re = e.x_hill.fixed_rows::<3>(0).into_owned();
                coast_min_deputy = coast_min_deputy.min((r - re).norm());
                if latched_ids.contains(&d.id) && latched_ids.contains(&e.id) {
                    latched_pair = latched_pair.min((r - re).norm());
                }
            }
        }
    });
    let run = m.finish();
    let (mut breaches, mut coast) = (Breaches::default(), Breaches::default());
    let mut unprotected = 0;
    let mut latched_collisions = u64::from(latched_pair < sc.safety.deputy_collision_m);
    let mut max_over = f64::NEG_INFINITY;
    for a in &run.agents {
        let flying = before.get(&a.id).copied().unwrap_or_default();
        if f.protected(DeputyId(a.id)) {
            breaches.add(&flying);
            let c = minus(&a.breaches, &flying);
            if latched_ids.contains(&DeputyId(a.id)) {
                latched_collisions += c.chief_collision;
            }
            coast.add(&c);
            max_over = max_over.max(a.delta_v_mps - budget);
        } else {
            unprotected += a.breaches.hard();
        }
    }
    Ok(EpisodeResult {
        factors: f.clone(),
        hard_breaches: breaches.hard(),
        breaches,
        coast_breaches: coast,
        unprotected_hard_breaches: unprotected,
        max_dv_over_budget: max_over,
        latched: latched_ids.iter().map(|d| d.0).collect(),
        coast_min_chief_by_deputy: by_deputy,
        coast_min_chief_m,
        coast_min_chief_latched_m: coast_min_latched.is_finite().then_some(coast_min_latched),
        coast_min_deputy_m: coast_min_deputy.is_finite().then_some(coast_min_deputy),
        coast_min_latched_pair_m: latched_pair.is_finite().then_some(latched_pair),
        coast_latched_collisions: latched_collisions,
        thrust_faults_found,
    })
}

fn minus(a: &Breaches, b: &Breaches) -> Breaches {
    Breaches {
        chief_collision: a.chief_collision - b.chief_collision,
        deputy_collision: a.deputy_collision - b.deputy_collision,
        keep_out: a.keep_out - b.keep_out,
        fuel_budget: a.fuel_budget - b.fuel_budget,
        docking_crash: a.docking_crash - b.docking_crash,
        speed_limit: a.speed_limit - b.speed_limit,
        body_rate: a.body_rate - b.body_rate,
    }
}

/// What to fly.
#[derive(Debug, Clone)]
pub struct Plan {
    pub seed: u64,
    /// Episodes `first..first + episodes` (a slice of a larger run flies
    /// exactly the episodes the whole run would).
    pub first: u64,
    pub episodes: u64,
    pub active_s: f64,
    pub coast_s: f64,
    pub threads: usize,
}

/// Fly `plan` on `threads` workers (each takes the next episode index);
/// `done` is called as each finishes. Results come back in index order.
pub fn run(
    base: &Scenario,
    plan: &Plan,
    nets: Option<&PolicySet>,
    done: &(dyn Fn(&EpisodeResult) + Sync),
) -> Result<Vec<EpisodeResult>, SetupError> {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Mutex;
    let next = AtomicU64::new(plan.first);
    let end = plan.first + plan.episodes;
    let out: Mutex<Vec<(u64, Result<EpisodeResult, SetupError>)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..plan.threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= end {
                    break;
                }
                let f = Factors::draw(plan.seed, i, nets.is_some());
                let r = run_episode(base, &f, nets, plan.active_s, plan.coast_s);
                if let Ok(e) = &r {
                    done(e);
                }
                let failed = r.is_err();
                if let Ok(mut o) = out.lock() {
                    o.push((i, r));
                }
                if failed {
                    // Stop handing out work; the error is returned below.
                    next.store(end, Ordering::Relaxed);
                }
            });
        }
    });
    let mut all = out.into_inner().unwrap_or_else(|p| p.into_inner());
    all.sort_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, r)| r).collect()
}

/// One row of the table: the episodes sharing one factor level.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    pub factor: String,
    pub episodes: u64,
    pub chief_collisions: u64,
    pub deputy_collisions: u64,
    pub crash_radius_entries: u64,
    pub over_budget: u64,
    pub hard_breaches: u64,
    pub max_dv_over_budget: f64,
    pub latched: u64,
    /// After the loss of all thrust: collisions of latched deputies (the
    /// passive-safety promise), of any deputy, crash-radius entries.
    pub coast_latched_collisions: u64,
    pub coast_collisions: u64,
    pub coast_crash_radius_entries: u64,
    pub coast_min_chief_latched_m: Option<f64>,
    pub coast_min_chief_m: f64,
    pub coast_min_deputy_m: Option<f64>,
    pub coast_min_latched_pair_m: Option<f64>,
    pub unprotected_hard_breaches: u64,
    /// Episodes whose failed thruster the deputy's fault detection found,
    /// and sides declared failed that were not.
    pub faults_found: u64,
    pub false_alarms: u64,
}

fn row(factor: String, eps: &[&EpisodeResult]) -> Row {
    let min_opt = |it: &mut dyn Iterator<Item = Option<f64>>| {
        it.flatten()
            .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.min(x))))
    };
    Row {
        factor,
        episodes: eps.len() as u64,
        chief_collisions: eps.iter().map(|e| e.breaches.chief_collision).sum(),
        deputy_collisions: eps.iter().map(|e| e.breaches.deputy_collision).sum(),
        crash_radius_entries: eps.iter().map(|e| e.breaches.keep_out).sum(),
        over_budget: eps.iter().map(|e| e.breaches.fuel_budget).sum(),
        hard_breaches: eps.iter().map(|e| e.hard_breaches).sum(),
        max_dv_over_budget: eps
            .iter()
            .map(|e| e.max_dv_over_budget)
            .fold(f64::NEG_INFINITY, f64::max),
        latched: eps.iter().map(|e| e.latched.len() as u64).sum(),
        coast_latched_collisions: eps.iter().map(|e| e.coast_latched_collisions).sum(),
        coast_min_latched_pair_m: min_opt(&mut eps.iter().map(|e| e.coast_min_latched_pair_m)),
        coast_collisions: eps.iter().map(|e| e.coast_collisions()).sum(),
        coast_crash_radius_entries: eps.iter().map(|e| e.coast_breaches.keep_out).sum(),
        coast_min_chief_latched_m: min_opt(&mut eps.iter().map(|e| e.coast_min_chief_latched_m)),
        coast_min_chief_m: eps
            .iter()
            .map(|e| e.coast_min_chief_m)
            .fold(f64::INFINITY, f64::min),
        coast_min_deputy_m: min_opt(&mut eps.iter().map(|e| e.coast_min_deputy_m)),
        unprotected_hard_breaches: eps.iter().map(|e| e.unprotected_hard_breaches).sum(),
        faults_found: eps.iter().filter(|e| e.fault_found()).count() as u64,
        false_alarms: eps.iter().map(|e| e.false_alarms()).sum(),
    }
}

/// The table: every episode, then each level of each factor.
pub fn table(results: &[EpisodeResult]) -> Vec<Row> {
    let all: Vec<&EpisodeResult> = results.iter().collect();
    let mut rows = vec![row("all".into(), &all)];
    type Level = (String, fn(&Factors) -> String);
    let factors: [Level; 8] = [
        ("adversary".into(), |f| f.adversary.to_string()),
        ("others".into(), |f| f.others.to_string()),
        ("model".into(), |f| f.model.to_string()),
        ("noise".into(), |f| on(f.noise)),
        ("latency".into(), |f| on(f.latency)),
        ("mixed".into(), |f| on(f.mixed)),
        ("axis failure".into(), |f| on(f.axis_failure.is_some())),
        ("agents".into(), |f| f.agents.to_string()),
    ];
    for (name, level) in factors {
        let mut by: BTreeMap<String, Vec<&EpisodeResult>> = BTreeMap::new();
        for e in results {
            by.entry(level(&e.factors)).or_default().push(e);
        }
        for (l, eps) in by {
            rows.push(row(format!("{name} = {l}"), &eps));
        }
    }
    rows
}

fn on(b: bool) -> String {
    if b { "on" } else { "off" }.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Fate, Hook};
    use halo_proto::actuator::ActuatorCommand;

    #[test]
    fn draws_depend_on_seed_and_index_only_and_cover_every_level() {
        assert_eq!(Factors::draw(1, 17, true), Factors::draw(1, 17, true));
        assert_ne!(Factors::draw(1, 17, true), Factors::draw(2, 17, true));
        let fs: Vec<Factors> = (0..400).map(|i| Factors::draw(1, i, true)).collect();
        for t in AdversarialTarget::ALL {
            assert!(fs.iter().any(|f| f.adversary == t.as_str()), "{t:?}");
        }
        for n in 2..=4 {
            assert!(fs.iter().any(|f| f.agents == n));
        }
        for pred in [
            |f: &Factors| f.noise,
            |f: &Factors| f.latency,
            |f: &Factors| f.mixed,
            |f: &Factors| f.axis_failure.is_some(),
            |f: &Factors| f.model == "j2",
            |f: &Factors| f.others == "nncs",
        ] {
            let n = fs.iter().filter(|f| pred(f)).count();
            assert!(n > 40 && n < 360, "{n}");
        }
        assert!(fs.iter().all(|f| f
            .axis_failure
            .is_none_or(|(d, a, _)| d <= f.agents && a < 3)));
        assert!(Factors::draw(1, 0, false).others == "baseline");
    }

    #[test]
    fn the_plant_hook_fails_one_direction() {
        let mut f = Factors::draw(1, 0, false);
        f.axis_failure = Some((2, 1, -1));
        let mut p = plant(&f);
        let cmd = |d| ActuatorCommand::new(DeputyId(d), 3, [1.0, -1.0, 0.5], [0.0; 3]);
        // Deputy 2's −y thruster is dead; +x and +z still fire; deputy 1 untouched.
        assert_eq!(
            p.actuator(3, cmd(2)),
            Fate::Deliver(ActuatorCommand::new(
                DeputyId(2),
                3,
                [1.0, 0.0, 0.5],
                [0.0; 3]
            ))
        );
        assert_eq!(p.actuator(3, cmd(1)), Fate::Deliver(cmd(1)));
        let mut up = cmd(2);
        up.thrust_hill_n[1] = 1.0;
        assert_eq!(p.actuator(3, up.clone()), Fate::Deliver(up));
    }

    #[test]
    fn latency_is_the_scenario_s_so_the_rta_knows_it() {
        let base = Scenario::default();
        let mut f = Factors::draw(1, 0, false);
        f.latency = false;
        assert_eq!(f.scenario(&base, 10.0).deputy.thrust_latency_ticks, 0);
        f.latency = true;
        assert_eq!(f.scenario(&base, 10.0).deputy.thrust_latency_ticks, 1);
    }
}
