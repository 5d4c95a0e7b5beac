//! The RTA in the flight software: its prediction model and constraint
//! set from the scenario.

use halo_rta::{Limits, Model};
use halo_rta::{Rta, RtaError};
use halo_world::scenario::Scenario;

/// The RTA's prediction model of a scenario's deputy.
pub fn rta_model(sc: &Scenario) -> Model {
    Model {
        n: sc.dynamics.mean_motion_radps,
        mass_kg: sc.deputy.mass_kg,
        u_max_n: sc.deputy.thrust_max_n,
        dt_s: sc.mission.dt_s,
        inertia_kgm2: nalgebra::Vector3::from(sc.deputy.inertia_kgm2),
        torque_max_nm: sc.deputy.torque_max_nm,
        wheel_inertia_kgm2: sc.deputy.wheel_inertia_kgm2,
        wheel_speed_max_radps: sc.deputy.wheel_speed_max_radps,
        thermal_power: sc.thermal_power,
        limits: Limits {
            chief_collision_m: sc.safety.chief_collision_m,
            deputy_collision_m: sc.safety.deputy_collision_m,
            keep_out_m: sc.safety.keep_out_m,
            body_rate_max_radps: sc.deputy.body_rate_max_radps,
        },
    }
}

/// The scenario's RTA (`None` for `rta.set = "off"`).
pub fn build_rta(sc: &Scenario) -> Result<Option<Rta>, RtaError> {
    match sc.rta.set.as_str() {
        "off" => Ok(None),
        set => Rta::new(set, rta_model(sc), sc.rta.fuel_budget_mps).map(Some),
    }
}

/// The RTA configuration as JSON text (the `RtaShow` answer).
pub fn config_json(rta: &Rta) -> String {
    let c = rta.config();
    serde_json::json!({
        "set": c.set,
        "constraints": c.constraints.iter().map(|k| serde_json::json!({
            "name": k.name,
            "hard": k.hardness == halo_rta::Hardness::Hard,
            "enabled": k.enabled,
            "rank": k.rank,
            "params": k.params.iter().map(|p| serde_json::json!({
                "name": p.name, "unit": p.unit, "value": p.value,
                "default": p.default, "min": p.min, "max": p.max,
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "sampled_data_guard": c.sampled_data_guard,
        "fuel_limit": {
            "enabled": c.fuel_limit.enabled,
            "budget_mps": c.fuel_limit.budget_mps,
            "latched": c.fuel_limit.latched,
        },
    })
    .to_string()
}
