//! The whole mission in one process, without zenoh: the same world, the
//! same flight software and the same fleet-message schedule as a lockstep
//! run over the plant bus and radio. Used by tests (a lockstep zenoh run
//! must match it bit for bit) and for quick evaluation.

use crate::controller::Controller;
use crate::flight::SetupError;
use crate::flight::{load_nets, FlightSoftware, RtaStats};
use crate::learn::planner::Nets;
use halo_dynamics::scenario::Scenario;
use halo_dynamics::world::{DeputyReport, World};
use halo_proto::DeputyId;
use std::collections::BTreeMap;

#[derive(Debug, Clone)]
pub struct InProcessRun {
    pub steps: u64,
    pub sim_time_s: f64,
    pub coverage_fraction: f64,
    /// First time the fleet's coverage reached 95 %, s.
    pub time_to_95_s: Option<f64>,
    pub collisions: u32,
    pub agents: Vec<DeputyReport>,
    pub rta: Vec<RtaStats>,
}

/// A mission flown tick by tick in this process.
pub struct Mission {
    pub sc: Scenario,
    pub world: World,
    pub crew: BTreeMap<DeputyId, FlightSoftware>,
    ids: Vec<DeputyId>,
    fleet_every: u64,
    max_ticks: u64,
    time_to_95_s: Option<f64>,
}

impl Mission {
    /// Deputies `1..=sc.agents.count`, each with the flight software `make` builds.
    pub fn new(
        sc: &Scenario,
        mut make: impl FnMut(DeputyId) -> Result<FlightSoftware, SetupError>,
    ) -> Result<Self, SetupError> {
        let mut world = World::new(sc.clone());
        let ids: Vec<DeputyId> = (1..=sc.agents.count).map(DeputyId).collect();
        let mut crew = BTreeMap::new();
        for id in &ids {
            // Ids are unique here, so a join cannot be refused.
            let _ = world.join(*id);
            crew.insert(*id, make(*id)?);
        }
        Ok(Self {
            fleet_every: ((sc.agents.fleet_period_s / sc.mission.dt_s).round() as u64).max(1),
            max_ticks: sc.max_ticks(),
            sc: sc.clone(),
            world,
            crew,
            ids,
            time_to_95_s: None,
        })
    }

    /// Every deputy flies `sc.agents.controller`, sharing `nets` (the
    /// `nncs` controller's networks, if any).
    pub fn with_nets(sc: &Scenario, nets: Option<&Nets>) -> Result<Self, SetupError> {
        let kind = sc.agents.controller;
        Self::new(sc, |id| {
            let c = Controller::with_nets(kind, sc, nets)?;
            FlightSoftware::with_controller(id, c, nets.cloned(), sc)
        })
    }

    /// Has the mission ended (time up, or coverage reached when that ends it)?
    pub fn done(&self) -> bool {
        self.world.tick >= self.max_ticks
            || (self.sc.mission.end_on_coverage
                && self.world.coverage_fraction() >= self.sc.mission.coverage_target)
    }

    /// One tick: every deputy senses and commands, fleet messages go out,
    /// the world steps.
    pub fn step(&mut self) {
        let mut act = BTreeMap::new();
        let mut outbox = Vec::new();
        for id in &self.ids {
            let Some(msg) = self.world.sensors(*id) else {
                continue;
            };
            let Some(fsw) = self.crew.get_mut(id) else {
                continue;
            };
            let Ok(out) = fsw.step(&msg) else { continue };
            let c = &out.command;
            act.insert(
                *id,
                self.world.saturate(*id, c.thrust_hill_n, c.torque_body_nm),
            );
            self.world.mark(*id, true);
            if out.observation.tick.is_multiple_of(self.fleet_every) {
                outbox.push(fsw.fleet_message(out.observation.tick));
            }
        }
        for m in outbox {
            for (id, fsw) in self.crew.iter_mut() {
                if *id != m.from {
                    fsw.knowledge.receive(m.clone());
                }
            }
        }
        self.world.step(&act);
        if self.time_to_95_s.is_none() && self.world.coverage_fraction() >= 0.95 {
            self.time_to_95_s = Some(self.world.t_s);
        }
    }

    pub fn finish(self) -> InProcessRun {
        InProcessRun {
            steps: self.world.tick,
            sim_time_s: self.world.t_s,
            coverage_fraction: self.world.coverage_fraction(),
            time_to_95_s: self.time_to_95_s,
            collisions: self.world.collisions,
            agents: self.world.deputy_reports(),
            rta: self.crew.into_values().map(|f| f.stats).collect(),
        }
    }
}

/// Fly deputies `1..=sc.agents.count` with `sc.agents.controller` until the
/// mission ends (the policy, if any, is loaded once and shared).
pub fn fly(sc: &Scenario) -> Result<InProcessRun, SetupError> {
    let kind = sc.agents.controller;
    let nets = load_nets(kind, sc)?;
    fly_with(sc, nets.as_ref())
}

/// As [`fly`], with the `nncs` controller's networks given.
pub fn fly_with(sc: &Scenario, nets: Option<&Nets>) -> Result<InProcessRun, SetupError> {
    let mut m = Mission::with_nets(sc, nets)?;
    while !m.done() {
        m.step();
    }
    Ok(m.finish())
}
