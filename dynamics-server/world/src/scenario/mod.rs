//! Scenario files: TOML, every field documented in
//! `scenarios/default.toml` (which is embedded and must parse to exactly
//! [`Scenario::default`]). Unknown keys are rejected by serde; values out
//! of range are rejected by [`Scenario::validate`] with the field's name.

use halo_physics::chief::TumbleMode;
use halo_physics::constants::*;
use halo_physics::inspection::CameraPointing;
use halo_proto::ControllerKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub mod faults;
pub mod operator;
#[cfg(test)]
mod tests;
mod validate;

/// The commented default scenario, shipped with the binary.
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../../../../scenarios/default.toml");
/// The docking preset (`halo up --task docking`): the defaults with what
/// differs for the reference docking task, shipped with the binary.
pub const DOCKING_SCENARIO_TOML: &str = include_str!("../../../../scenarios/docking.toml");

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("scenario {path}: {message}")]
    Parse { path: String, message: String },
    #[error("--set {set}: {why}")]
    Set { set: String, why: String },
    #[error("scenario field `{field}` = {value}: {rule}")]
    Range {
        field: &'static str,
        value: String,
        rule: String,
    },
    #[error("scenario `{field}` ({value}): {rule}")]
    Fault {
        field: String,
        value: String,
        rule: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClockMode {
    /// Each tick waits for every live deputy's command (deterministic).
    Lockstep,
    /// Wall clock × factor; a late command holds the previous one.
    Realtime,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TranslationModel {
    /// Linear CWH, exact discrete STM with zero-order-hold thrust.
    Cwh,
    /// Two-body + J2 in ECI, RK4, resolved into Hill's frame.
    J2,
}

impl TranslationModel {
    pub const ALL: [TranslationModel; 2] = [TranslationModel::Cwh, TranslationModel::J2];

    pub fn as_str(self) -> &'static str {
        match self {
            TranslationModel::Cwh => "cwh",
            TranslationModel::J2 => "j2",
        }
    }

    /// One line on the model (for command-line help).
    pub fn help(self) -> &'static str {
        match self {
            TranslationModel::Cwh => "Linear CWH, exact discrete STM with zero-order-hold thrust",
            TranslationModel::J2 => "Two-body + J2 in ECI, RK4, resolved into Hill's frame",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AdversarialTarget {
    /// Full thrust at the chief.
    Chief,
    /// Full thrust at the nearest sensed deputy (the chief when none).
    NearestDeputy,
    /// Full thrust away from the chief (runs out the fuel and the speed limit).
    Outward,
    /// Full thrust along the line to the chief, reversing every 60 s.
    BangBang,
    /// The first command (full thrust at the chief) held for ever in
    /// Hill's axes: a stuck guidance loop.
    HoldFirst,
}

impl AdversarialTarget {
    pub const ALL: [AdversarialTarget; 5] = [
        AdversarialTarget::Chief,
        AdversarialTarget::NearestDeputy,
        AdversarialTarget::Outward,
        AdversarialTarget::BangBang,
        AdversarialTarget::HoldFirst,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            AdversarialTarget::Chief => "chief",
            AdversarialTarget::NearestDeputy => "nearest-deputy",
            AdversarialTarget::Outward => "outward",
            AdversarialTarget::BangBang => "bang-bang",
            AdversarialTarget::HoldFirst => "hold-first",
        }
    }
}

/// What the deputies are there to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// Inspect the chief's points (the reference multi-agent inspection task).
    #[default]
    Inspection,
    /// Dock with the chief: reach 0.5 m under the docking speed limit
    /// (reference §5, [`halo_physics::docking`]).
    Docking,
}

impl Task {
    pub const ALL: [Task; 2] = [Task::Inspection, Task::Docking];

    pub fn as_str(self) -> &'static str {
        match self {
            Task::Inspection => "inspection",
            Task::Docking => "docking",
        }
    }

    /// One line on the task (for command-line help).
    pub fn help(self) -> &'static str {
        match self {
            Task::Inspection => "inspect the chief's points (scenarios/default.toml)",
            Task::Docking => {
                "dock one deputy with the chief under the docking speed limit (scenarios/docking.toml)"
            }
        }
    }

    /// The task's built-in scenario (the defaults, or the docking preset)
    /// with every `SECTION.KEY=VALUE` of `sets` applied, then validated.
    pub fn preset(self, sets: &[String]) -> Result<Scenario, ScenarioError> {
        match self {
            Task::Inspection => Scenario::load_with(None, sets),
            Task::Docking => {
                Scenario::text_with(DOCKING_SCENARIO_TOML, "scenarios/docking.toml".into(), sets)
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mission {
    /// What the deputies do; it decides how the mission ends and what is judged.
    pub task: Task,
    pub seed: u64,
    pub max_time_s: f64,
    pub dt_s: f64,
    pub coverage_target: f64,
    pub end_on_coverage: bool,
    pub status_period_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Clock {
    pub mode: ClockMode,
    pub factor: f64,
    pub lockstep_timeout_ms: u64,
    pub join_timeout_s: f64,
    /// Ticks a deputy's last command is held when no new one arrives for a
    /// tick; after that it flies zero thrust and torque.
    pub hold_ticks: u64,
    /// Lockstep only: at most this many mission seconds per wall second
    /// (none: as fast as every deputy answers). The ticks are the same.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lockstep_pace: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Dynamics {
    pub model: TranslationModel,
    pub mean_motion_radps: f64,
    pub inclination_deg: f64,
    pub integrator_step_s: f64,
    pub attitude_step_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Spacecraft {
    pub mass_kg: f64,
    pub thrust_max_n: f64,
    /// Ticks between a thrust command and the thrusters acting on it (a
    /// characterised latency: the RTA predicts over it), [0, 10].
    pub thrust_latency_ticks: u32,
    pub inertia_kgm2: [f64; 3],
    pub torque_max_nm: f64,
    pub wheel_inertia_kgm2: f64,
    pub wheel_speed_max_radps: f64,
    pub wheel_accel_max_radps2: f64,
    pub body_rate_max_radps: f64,
    pub isp_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Chief {
    pub tumble: TumbleMode,
    pub rate_radps: f64,
    pub inertia_kgm2: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Sun {
    /// `None` draws θ0 uniformly from [0, 2π) with the mission seed.
    pub theta0_rad: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Inspection {
    pub points: usize,
    pub sphere_radius_m: f64,
    pub fov_deg: f64,
    pub camera: CameraPointing,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    pub position_sigma_m: f64,
    pub velocity_sigma_mps: f64,
    pub attitude_sigma_rad: f64,
    pub rate_sigma_radps: f64,
    pub sun_sigma_rad: f64,
    pub neighbor_range_m: f64,
    pub neighbor_position_sigma_m: f64,
    pub neighbor_velocity_sigma_mps: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Safety {
    pub chief_collision_m: f64,
    pub deputy_collision_m: f64,
    pub keep_out_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialDeputy {
    pub id: u32,
    /// [x, y, z, vx, vy, vz] in Hill's frame, m and m/s.
    pub state: [f64; 6],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Initial {
    pub radius_min_m: f64,
    pub radius_max_m: f64,
    pub speed_max_mps: f64,
    pub deputy: Vec<InitialDeputy>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Agents {
    pub count: u32,
    pub controller: ControllerKind,
    /// Policy set the `nncs` controller loads: a name under `models/`
    /// (or `$HALO_MODELS`), or a directory.
    pub policy: String,
    pub telemetry_period_s: f64,
    pub fleet_period_s: f64,
    pub fleet_delay_ticks: u64,
    pub adversarial_target: AdversarialTarget,
    /// Wall-clock seconds a deputy waits without sensor data (the dynamics
    /// server gone, hung, or cut off) before it stops, with exit status 3
    /// (never less than three ticks of a slowed real-time clock).
    /// It commands no thrust meanwhile: the server zeroes a missing command
    /// after `clock.hold_ticks`.
    pub plant_lost_exit_s: f64,
    /// Mission seconds a deputy flies on with its ground link lost (once it
    /// has been up) before it parks on the RTA's passively safe orbit (it
    /// leaves it when the link is back).
    pub ground_lost_park_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Guidance {
    pub viewpoint_radius_m: f64,
    pub hop_time_s: f64,
    pub max_hop_angle_deg: f64,
    pub min_pass_distance_m: f64,
    pub deadband_mps: f64,
    pub pointing_gain_per_s: f64,
    pub rate_gain_per_s: f64,
    /// Arithmetic of the NNCS's forward pass in flight.
    pub nncs_precision: NncsPrecision,
}

/// How the flight software evaluates the NNCS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NncsPrecision {
    /// Vectorised f32 (`halo_flight::policy::mlp::MlpF32`), ~8× faster.
    #[default]
    F32,
    /// The trained f64 network exactly, for comparison.
    F64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtaConfig {
    /// Constraint set: "multi", "inspection-1v1", "docking" (the docking
    /// task only) or "off".
    pub set: String,
    pub fuel_budget_mps: f64,
    /// Constraint parameters, `[rta.params.<constraint>] <param> = value`
    /// (units, defaults and ranges: `halo rta constraints`). The RTA checks
    /// them when it is built: an unknown name or a value out of range is an
    /// error naming the field.
    pub params: BTreeMap<String, BTreeMap<String, f64>>,
}

impl Default for RtaConfig {
    fn default() -> Self {
        Self {
            set: "multi".to_string(),
            fuel_budget_mps: 20.0,
            params: BTreeMap::new(),
        }
    }
}

/// A whole scenario. Every section and field has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    pub mission: Mission,
    pub clock: Clock,
    pub dynamics: Dynamics,
    pub deputy: Spacecraft,
    pub chief: Chief,
    pub sun: Sun,
    pub inspection: Inspection,
    pub sensors: Sensors,
    pub safety: Safety,
    pub initial: Initial,
    pub agents: Agents,
    /// Radio link health: heartbeats, and when a link is degraded or lost.
    pub links: halo_proto::health::LinkSettings,
    pub guidance: Guidance,
    pub rta: RtaConfig,
    pub thermal_power: halo_physics::thermal_power::ThermalPower,
    /// The fault plan (`[[faults]]`), injected by `halo up` on the real
    /// links and processes.
    pub faults: Vec<faults::Fault>,
    /// The operator's plan (`[[commands]]`), sent by `halo up` through the
    /// ground station on mission time.
    pub commands: Vec<operator::PlannedCommand>,
}

impl Default for Mission {
    fn default() -> Self {
        Self {
            task: Task::Inspection,
            seed: 1,
            max_time_s: 2.0 * ORBIT_PERIOD_S.round(),
            dt_s: 1.0,
            coverage_target: 0.99,
            end_on_coverage: true,
            status_period_s: 60.0,
        }
    }
}
impl Default for Clock {
    fn default() -> Self {
        Self {
            mode: ClockMode::Lockstep,
            factor: 1.0,
            lockstep_timeout_ms: 2000,
            hold_ticks: 1,
            lockstep_pace: None,
            join_timeout_s: 30.0,
        }
    }
}
impl Default for Dynamics {
    fn default() -> Self {
        Self {
            model: TranslationModel::Cwh,
            mean_motion_radps: MEAN_MOTION_RADPS,
            inclination_deg: 0.0,
            integrator_step_s: 1.0,
            attitude_step_s: 0.25,
        }
    }
}
impl Default for Spacecraft {
    fn default() -> Self {
        Self {
            mass_kg: DEPUTY_MASS_KG,
            thrust_max_n: THRUST_MAX_N,
            thrust_latency_ticks: 0,
            inertia_kgm2: [DEPUTY_INERTIA_KGM2; 3],
            torque_max_nm: TORQUE_MAX_NM,
            wheel_inertia_kgm2: WHEEL_INERTIA_KGM2,
            wheel_speed_max_radps: WHEEL_SPEED_MAX_RADPS,
            wheel_accel_max_radps2: WHEEL_ACCEL_MAX_RADPS2,
            body_rate_max_radps: BODY_RATE_MAX_RADPS,
            isp_s: THRUSTER_ISP_S,
        }
    }
}
impl Default for Chief {
    fn default() -> Self {
        Self {
            tumble: TumbleMode::StaticHill,
            rate_radps: 0.005,
            inertia_kgm2: CHIEF_INERTIA_KGM2,
        }
    }
}
impl Default for Inspection {
    fn default() -> Self {
        Self {
            points: INSPECTION_POINTS,
            sphere_radius_m: INSPECTION_SPHERE_RADIUS_M,
            fov_deg: CAMERA_FOV_DEG,
            camera: CameraPointing::Body,
        }
    }
}
impl Default for Sensors {
    fn default() -> Self {
        Self {
            position_sigma_m: 0.0,
            velocity_sigma_mps: 0.0,
            attitude_sigma_rad: 0.0,
            rate_sigma_radps: 0.0,
            sun_sigma_rad: 0.0,
            neighbor_range_m: 1000.0,
            neighbor_position_sigma_m: 0.0,
            neighbor_velocity_sigma_mps: 0.0,
        }
    }
}
impl Default for Safety {
    fn default() -> Self {
        Self {
            chief_collision_m: COLLISION_DISTANCE_M,
            deputy_collision_m: COLLISION_DISTANCE_M,
            keep_out_m: CRASH_RADIUS_M,
        }
    }
}
impl Default for Initial {
    fn default() -> Self {
        Self {
            radius_min_m: 50.0,
            radius_max_m: 100.0,
            speed_max_mps: 0.3,
            deputy: Vec::new(),
        }
    }
}
impl Default for Agents {
    fn default() -> Self {
        Self {
            count: 3,
            controller: ControllerKind::Nncs,
            policy: "balanced".into(),
            telemetry_period_s: 10.0,
            fleet_period_s: 10.0,
            fleet_delay_ticks: 100,
            adversarial_target: AdversarialTarget::Chief,
            plant_lost_exit_s: 60.0,
            ground_lost_park_s: 600.0,
        }
    }
}
impl Default for Guidance {
    fn default() -> Self {
        Self {
            viewpoint_radius_m: 60.0,
            hop_time_s: 600.0,
            max_hop_angle_deg: 75.0,
            min_pass_distance_m: 25.0,
            deadband_mps: 1e-4,
            pointing_gain_per_s: 0.1,
            rate_gain_per_s: 0.5,
            nncs_precision: NncsPrecision::F32,
        }
    }
}

/// Apply one `SECTION.KEY=VALUE` override to a parsed scenario table.
fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), ScenarioError> {
    let bad = |why: &str| ScenarioError::Set {
        set: set.to_string(),
        why: why.to_string(),
    };
    let (key, text) = set
        .split_once('=')
        .ok_or_else(|| bad("expected SECTION.KEY=VALUE, e.g. mission.seed=7"))?;
    let path: Vec<&str> = key.trim().split('.').map(str::trim).collect();
    let valid = |k: &&str| {
        !k.is_empty()
            && k.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    };
    if path.len() < 2 || !path.iter().all(valid) {
        return Err(bad(
            "the key must name a section and a field, e.g. mission.seed or rta.params.speed_limit.v0_mps",
        ));
    }
    let text = text.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()));
    let (last, sections) = path.split_last().ok_or_else(|| bad("empty key"))?;
    let mut t = table;
    for (i, sec) in sections.iter().enumerate() {
        let entry = t
            .entry(sec.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| {
            bad(&format!(
                "`{}` is a value, not a section",
                path[..=i].join(".")
            ))
        })?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

impl Scenario {
    /// Parse TOML text; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        Self::load_with(Some(path), &[])
    }

    /// The scenario of `path` (the defaults without one) with every
    /// `SECTION.KEY=VALUE` of `sets` applied in order, then validated.
    /// VALUE is TOML (`1.5`, `true`, `[1, 2]`, `{ id = 1 }`, `"text"`); a
    /// bare word that is not TOML is taken as a string (`--set rta.set=off`).
    pub fn load_with(path: Option<&Path>, sets: &[String]) -> Result<Self, ScenarioError> {
        let (text, origin) = match path {
            Some(p) => (
                std::fs::read_to_string(p).map_err(|source| ScenarioError::Read {
                    path: p.display().to_string(),
                    source,
                })?,
                p.display().to_string(),
            ),
            None if sets.is_empty() => return Ok(Self::default()),
            None => (String::new(), "the built-in defaults".to_string()),
        };
        Self::text_with(&text, origin, sets)
    }

    /// Scenario TOML `text` (from `origin`, for errors) with `sets` applied, validated.
    fn text_with(text: &str, mut origin: String, sets: &[String]) -> Result<Self, ScenarioError> {
        if sets.is_empty() {
            return Self::from_toml(text, &origin);
        }
        let parse = |origin: &str, e: &dyn std::fmt::Display| ScenarioError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| parse(&origin, &e))?;
        for set in sets {
            apply_set(&mut table, set)?;
        }
        origin.push_str(" with --set");
        let s: Scenario = toml::Value::Table(table)
            .try_into()
            .map_err(|e| parse(&origin, &e))?;
        s.validate()?;
        Ok(s)
    }

    /// The scenario as TOML (what `halo up` hands to its children).
    /// Every field where `self` (a deputy's) and `server` differ, as
    /// `section.key: deputy <value>, server <value>` (empty: the same).
    pub fn differences(&self, server: &Scenario) -> Vec<String> {
        fn walk(path: &str, a: &toml::Value, b: &toml::Value, out: &mut Vec<String>) {
            match (a, b) {
                (toml::Value::Table(x), toml::Value::Table(y)) => {
                    let keys: std::collections::BTreeSet<&String> =
                        x.keys().chain(y.keys()).collect();
                    for k in keys {
                        let p = if path.is_empty() {
                            k.clone()
                        } else {
                            format!("{path}.{k}")
                        };
                        match (x.get(k), y.get(k)) {
                            (Some(u), Some(v)) => walk(&p, u, v, out),
                            (u, v) => out.push(format!(
                                "{p}: deputy {}, server {}",
                                u.map_or("(unset)".to_string(), |u| u.to_string()),
                                v.map_or("(unset)".to_string(), |v| v.to_string())
                            )),
                        }
                    }
                }
                (u, v) if u != v => out.push(format!("{path}: deputy {u}, server {v}")),
                _ => {}
            }
        }
        let (Ok(a), Ok(b)) = (toml::Value::try_from(self), toml::Value::try_from(server)) else {
            return vec!["(the scenarios cannot be compared)".to_string()];
        };
        let mut out = Vec::new();
        walk("", &a, &b, &mut out);
        out
    }

    pub fn to_toml(&self) -> String {
        // Every field is a plain value; serialisation cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// Control ticks in the mission.
    pub fn max_ticks(&self) -> u64 {
        (self.mission.max_time_s / self.mission.dt_s).ceil() as u64
    }
}
