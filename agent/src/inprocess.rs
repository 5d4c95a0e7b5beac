//! The whole mission in one process, without zenoh: the same world, the
//! same controllers and the same fleet-message schedule as a lockstep run
//! over the plant bus and radio. Used by tests (a lockstep zenoh run must
//! match it bit for bit) and for quick evaluation.

use crate::controller::Controller;
use crate::knowledge::Knowledge;
use crate::observation::Observation;
use halo_dynamics::scenario::Scenario;
use halo_dynamics::world::{Actuation, DeputyReport, World};
use halo_proto::fleet::FleetMessage;
use halo_proto::DeputyId;
use std::collections::BTreeMap;

#[derive(Debug, Clone)]
pub struct InProcessRun {
    pub steps: u64,
    pub sim_time_s: f64,
    pub coverage_fraction: f64,
    pub collisions: u32,
    pub agents: Vec<DeputyReport>,
}

/// Fly deputies `1..=sc.agents.count` until the mission ends.
pub fn fly(sc: &Scenario) -> InProcessRun {
    let mut world = World::new(sc.clone());
    let ids: Vec<DeputyId> = (1..=sc.agents.count).map(DeputyId).collect();
    let mut crew: BTreeMap<DeputyId, (Controller, Knowledge)> = BTreeMap::new();
    for id in &ids {
        // Ids are unique here, so a join cannot be refused.
        let _ = world.join(*id);
        crew.insert(
            *id,
            (
                Controller::new(sc.agents.controller, sc),
                Knowledge::new(*id, sc.inspection.points, sc.agents.fleet_delay_ticks),
            ),
        );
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
            let Ok(obs) = Observation::try_from(&msg) else {
                continue;
            };
            let Some((ctl, know)) = crew.get_mut(id) else {
                continue;
            };
            know.advance(obs.tick);
            let _ = know.apply_own(&msg.new_points);
            let cmd = ctl.command(&obs, know);
            let a: Actuation =
                world.saturate(*id, cmd.thrust_hill_n.into(), cmd.torque_body_nm.into());
            act.insert(*id, a);
            world.mark(*id, true);
            if obs.tick % fleet_every == 0 {
                outbox.push(FleetMessage {
                    from: *id,
                    tick: obs.tick,
                    intent: ctl.intent(),
                    seen_points: know.seen_indices(),
                });
            }
        }
        for m in outbox {
            for (id, (_, know)) in crew.iter_mut() {
                if *id != m.from {
                    know.receive(m.clone());
                }
            }
        }
        world.step(&act);
    }
    InProcessRun {
        steps: world.tick,
        sim_time_s: world.t_s,
        coverage_fraction: world.coverage_fraction(),
        collisions: world.collisions,
        agents: world.deputy_reports(),
    }
}
