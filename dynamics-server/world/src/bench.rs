//! In-process throughput of the world models (`halo bench dynamics`).

use crate::scenario::{Scenario, TranslationModel};
use crate::world::World;
use halo_physics::cwh::{CwhStep, State6};
use halo_proto::DeputyId;
use nalgebra::{Vector3, Vector6};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct ModelRate {
    pub model: &'static str,
    pub deputies: usize,
    pub deputy_steps: u64,
    pub seconds: f64,
    pub deputy_steps_per_s: f64,
}

fn rate(model: &'static str, deputies: usize, steps: u64, secs: f64) -> ModelRate {
    ModelRate {
        model,
        deputies,
        deputy_steps: steps,
        seconds: secs,
        deputy_steps_per_s: steps as f64 / secs,
    }
}

/// CWH translation only: the exact discrete STM on `deputies` states.
pub fn cwh_only(deputies: usize, ticks: u64) -> ModelRate {
    let sc = Scenario::default();
    let step = CwhStep::new(
        sc.dynamics.mean_motion_radps,
        sc.mission.dt_s,
        sc.deputy.mass_kg,
    );
    let mut xs: Vec<State6> = (0..deputies)
        .map(|i| Vector6::new(50.0 + i as f64, 10.0, -5.0, 0.01, -0.1, 0.02))
        .collect();
    let u = Vector3::new(0.01, -0.02, 0.0);
    let t0 = Instant::now();
    for _ in 0..ticks {
        for x in xs.iter_mut() {
            *x = step.step(x, &u);
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    std::hint::black_box(&xs);
    rate("cwh", deputies, ticks * deputies as u64, secs)
}

/// The whole world step: translation, 6-DOF attitude with wheels, chief
/// tumble, collision checks and the inspection test over every point.
pub fn full_world(model: TranslationModel, deputies: usize, ticks: u64) -> ModelRate {
    let mut sc = Scenario::default();
    sc.dynamics.model = model;
    sc.chief.tumble = halo_physics::chief::TumbleMode::Chaotic;
    sc.initial.radius_min_m = 60.0;
    sc.initial.radius_max_m = 200.0;
    let mut w = World::new(sc);
    for i in 1..=deputies as u32 {
        let _ = w.join(DeputyId(i));
    }
    let act: BTreeMap<DeputyId, _> = (1..=deputies as u32)
        .map(|i| {
            (
                DeputyId(i),
                w.saturate(DeputyId(i), [0.001, 0.0, -0.001], [1e-5, 0.0, 0.0]),
            )
        })
        .collect();
    let t0 = Instant::now();
    for _ in 0..ticks {
        w.step(&act);
    }
    let secs = t0.elapsed().as_secs_f64();
    let name = match model {
        TranslationModel::Cwh => "cwh+6dof+inspection",
        TranslationModel::J2 => "j2+6dof+inspection",
    };
    rate(name, deputies, ticks * deputies as u64, secs)
}
