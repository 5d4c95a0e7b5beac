//! The whole mission in one process, without zenoh: the same world, the
//! same flight software and the same fleet-message schedule as a lockstep
//! run over the plant bus and radio. Used by tests (a lockstep zenoh run
//! must match it bit for bit) and for quick evaluation.

use crate::flight::{FlightSoftware, RtaStats};
use crate::rta::RtaError;
use halo_dynamics::scenario::Scenario;
use halo_dynamics::world::{DeputyReport, World};
use halo_proto::DeputyId;
use std::collections::BTreeMap;

#[derive(Debug, Clone)]
pub struct InProcessRun {
    pub steps: u64,
    pub sim_time_s: f64,
    pub coverage_fraction: f64,
    pub collisions: u32,
    pub agents: Vec<DeputyReport>,
    pub rta: Vec<RtaStats>,
}

/// Fly deputies `1..=sc.agents.count` until the mission ends.
pub fn fly(sc: &Scenario) -> Result<InProcessRun, RtaError> {
    let mut world = World::new(sc.clone());
    let ids: Vec<DeputyId> = (1..=sc.agents.count).map(DeputyId).collect();
    let mut crew: BTreeMap<DeputyId, FlightSoftware> = BTreeMap::new();
    for id in &ids {
        // Ids are unique here, so a join cannot be refused.
        let _ = world.join(*id);
        crew.insert(*id, FlightSoftware::new(*id, sc.agents.controller, sc)?);
    }
    let fleet_every = ((sc.agents.fleet_period_s / sc.mission.dt_s).round() as u64).max(1);
    let max_ticks = sc.max_ticks();
    while world.tick < max_ticks
        && !(sc.mission.end_on_coverage && world.coverage_fraction() >= sc.mission.coverage_target)
    {
        let mut act = BTreeMap::new();
        let mut outbox = Vec::new();
        for id in &ids {
            let Some(msg) = world.sensors(*id) else {
                continue;
            };
            let Some(fsw) = crew.get_mut(id) else {
                continue;
            };
            let Ok(out) = fsw.step(&msg) else { continue };
            let c = &out.command;
            act.insert(*id, world.saturate(*id, c.thrust_hill_n, c.torque_body_nm));
            world.mark(*id, true);
            if out.observation.tick.is_multiple_of(fleet_every) {
                outbox.push(fsw.fleet_message(out.observation.tick));
            }
        }
        for m in outbox {
            for (id, fsw) in crew.iter_mut() {
                if *id != m.from {
                    fsw.knowledge.receive(m.clone());
                }
            }
        }
        world.step(&act);
    }
    Ok(InProcessRun {
        steps: world.tick,
        sim_time_s: world.t_s,
        coverage_fraction: world.coverage_fraction(),
        collisions: world.collisions,
        agents: world.deputy_reports(),
        rta: crew.into_values().map(|f| f.stats).collect(),
    })
}
