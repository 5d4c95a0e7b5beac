//! The RTA in the flight software: its prediction model and envelope from
//! the scenario, the scenario's parameter overrides, the state it reads
//! from an observation, and how its configuration and refusals travel to
//! the ground (typed, in `halo-proto`).

use crate::observation::Observation;
use halo_proto::command::{ConstraintReport, FuelLimitReport, ParamReport, Refusal, RtaReport};
use halo_rta::{Hardness, Limits, Model, ParamError, Peer, Rta, RtaError, RtaState};
use halo_world::scenario::Scenario;

/// The RTA's prediction model of a scenario's deputy, with the envelope of
/// its `[safety]` section and the deputy's body-rate limit.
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

/// A scenario's `[rta.params]` entry the RTA refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioRtaError {
    #[error(transparent)]
    Set(#[from] RtaError),
    #[error("scenario field `rta.params.{constraint}`: no such constraint; known: {}", halo_rta::sets::CONSTRAINT_NAMES.join(", "))]
    UnknownConstraint { constraint: String },
    #[error("scenario field `rta.params.{constraint}.{param}`: {source}")]
    Param {
        constraint: String,
        param: String,
        source: ParamError,
    },
}

/// The scenario's RTA (`None` for `rta.set = "off"`), with every
/// `[rta.params.<constraint>]` value applied. A parameter of a constraint
/// the set does not hold is checked against the constraint's own table and
/// otherwise ignored, so one scenario serves every set.
pub fn build_rta(sc: &Scenario) -> Result<Option<Rta>, ScenarioRtaError> {
    let model = rta_model(sc);
    // Validate every override, whichever set flies.
    let mut all = Rta::new("multi", model, sc.rta.fuel_budget_mps)?;
    apply_params(&mut all, sc)?;
    match sc.rta.set.as_str() {
        "off" => Ok(None),
        set => {
            let mut rta = Rta::new(set, model, sc.rta.fuel_budget_mps)?;
            apply_params(&mut rta, sc)?;
            Ok(Some(rta))
        }
    }
}

fn apply_params(rta: &mut Rta, sc: &Scenario) -> Result<(), ScenarioRtaError> {
    let held = rta.constraint_names();
    for (constraint, params) in &sc.rta.params {
        if !halo_rta::sets::CONSTRAINT_NAMES.contains(&constraint.as_str()) {
            return Err(ScenarioRtaError::UnknownConstraint {
                constraint: constraint.clone(),
            });
        }
        if !held.contains(&constraint.as_str()) {
            continue;
        }
        for (param, value) in params {
            match rta.set_param(constraint, param, *value) {
                Ok(()) => {}
                Err(RtaError::Param(source)) => {
                    return Err(ScenarioRtaError::Param {
                        constraint: constraint.clone(),
                        param: param.clone(),
                        source,
                    })
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
    Ok(())
}

/// What the RTA reads from one observation, with the sensed `peers`.
pub fn rta_state(obs: &Observation, peers: Vec<Peer>, wheel_inertia_kgm2: f64) -> RtaState {
    RtaState::at(obs.r_hill_m, obs.v_hill_mps, obs.sun_hill)
        .with_peers(peers)
        .with_delta_v_used(obs.delta_v_used_mps)
        .at_time(obs.t_s)
        .with_attitude(
            obs.q_body_to_hill,
            obs.w_body_radps,
            obs.wheel_speed_radps * wheel_inertia_kgm2,
        )
        .with_thermal_power(obs.temperature_k, obs.battery_j, obs.battery_capacity_j)
}

/// The RTA's configuration as the ground receives it.
pub fn report(rta: &Rta) -> RtaReport {
    let c = rta.config();
    let help = rta.help();
    RtaReport {
        set: c.set,
        constraints: c
            .constraints
            .into_iter()
            .map(|k| ConstraintReport {
                name: k.name.to_string(),
                hard: k.hardness == Hardness::Hard,
                enabled: k.enabled,
                rank: k.rank,
                help: help
                    .iter()
                    .find(|(n, ..)| *n == k.name)
                    .map(|(_, _, text, _)| text.to_string())
                    .unwrap_or_default(),
                params: k
                    .params
                    .into_iter()
                    .map(|p| ParamReport {
                        name: p.name.to_string(),
                        unit: p.unit.to_string(),
                        value: p.value,
                        default: p.default,
                        min: p.min,
                        max: p.max,
                        doc: p.doc.to_string(),
                    })
                    .collect(),
            })
            .collect(),
        sampled_data_guard: c.sampled_data_guard,
        fuel_limit: FuelLimitReport {
            enabled: c.fuel_limit.enabled,
            budget_mps: c.fuel_limit.budget_mps,
            latched: c.fuel_limit.latched,
        },
    }
}

/// Why the RTA refused a ground command, typed for the wire.
pub fn refusal(rta: &Rta, e: RtaError) -> Refusal {
    let names = || {
        rta.constraint_names()
            .into_iter()
            .map(str::to_string)
            .collect()
    };
    match e {
        RtaError::UnknownSet(set) => Refusal::UnknownConstraint {
            constraint: set,
            known: names(),
        },
        RtaError::UnknownConstraint(constraint) => Refusal::UnknownConstraint {
            constraint,
            known: names(),
        },
        RtaError::HardCannotBeDisabled(constraint) => Refusal::HardConstraint { constraint },
        RtaError::BadPriority { expected, got } => Refusal::BadPriority { expected, got },
        RtaError::Param(ParamError::Unknown {
            constraint,
            param,
            known,
        }) => Refusal::UnknownParameter {
            constraint,
            param,
            known: known.into_iter().map(str::to_string).collect(),
        },
        RtaError::Param(ParamError::OutOfRange {
            constraint,
            param,
            value,
            unit,
            min,
            max,
            old,
        }) => Refusal::OutOfRange {
            constraint,
            param,
            value,
            unit: unit.to_string(),
            min,
            max,
            kept: old,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn with_param(c: &str, p: &str, v: f64) -> Scenario {
        let mut sc = Scenario::default();
        sc.rta.params = BTreeMap::from([(c.to_string(), BTreeMap::from([(p.to_string(), v)]))]);
        sc
    }

    fn value(rta: &Rta, c: &str, p: &str) -> f64 {
        rta.params(c)
            .unwrap()
            .into_iter()
            .find(|x| x.name == p)
            .unwrap()
            .value
    }

    #[test]
    fn scenario_parameters_move_the_barriers_and_bad_ones_name_the_field() {
        let rta = build_rta(&with_param("speed_limit", "v0_mps", 0.3))
            .unwrap()
            .unwrap();
        assert_eq!(value(&rta, "speed_limit", "v0_mps"), 0.3);
        let e = build_rta(&with_param("speed_limit", "v0_mps", 99.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rta.params.speed_limit.v0_mps") && e.contains("[0, 10] m/s"),
            "{e}"
        );
        let e = build_rta(&with_param("speed_limit", "v9", 1.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("v0_mps, v1_per_s"), "{e}");
        let e = build_rta(&with_param("warp_drive", "c", 1.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rta.params.warp_drive") && e.contains("chief_collision"),
            "{e}"
        );
        // A constraint the set does not hold: checked, then ignored.
        let mut sc = with_param("deputy_collision", "margin_m", 1.0);
        sc.rta.set = "inspection-1v1".into();
        assert!(build_rta(&sc).unwrap().is_some());
        sc.rta
            .params
            .get_mut("deputy_collision")
            .unwrap()
            .insert("margin_m".into(), -1.0);
        assert!(build_rta(&sc).is_err());
    }

    #[test]
    fn the_envelope_comes_from_the_scenario() {
        let mut sc = Scenario::default();
        sc.safety.chief_collision_m = 12.0;
        sc.safety.keep_out_m = 20.0;
        sc.deputy.body_rate_max_radps = 0.02;
        let rta = build_rta(&sc).unwrap().unwrap();
        assert_eq!(value(&rta, "chief_collision", "radius_m"), 12.0);
        assert_eq!(value(&rta, "chief_collision", "margin_m"), 8.5);
        assert_eq!(value(&rta, "angular_velocity", "w_max_radps"), 0.02);
        // The defaults are the reference envelope exactly.
        let d = build_rta(&Scenario::default()).unwrap().unwrap();
        assert_eq!(value(&d, "chief_collision", "margin_m"), 5.5);
        assert_eq!(value(&d, "passively_safe", "radius_m"), 10.0);
    }
}
