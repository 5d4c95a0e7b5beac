//! Every scenario field's range, checked with the field's name.

use super::{Scenario, ScenarioError, Task};
use halo_proto::ControllerKind;

fn check(field: &'static str, value: f64, ok: bool, rule: &str) -> Result<(), ScenarioError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::Range {
            field,
            value: value.to_string(),
            rule: rule.to_string(),
        })
    }
}

macro_rules! positive {
    ($field:literal, $v:expr) => {
        check($field, $v, $v > 0.0, "must be a finite number > 0")?
    };
}
macro_rules! non_negative {
    ($field:literal, $v:expr) => {
        check($field, $v, $v >= 0.0, "must be a finite number ≥ 0")?
    };
}

impl Scenario {
    /// What the task allows: docking flies one deputy, under the docking
    /// set or none, with a controller that can dock; inspection never
    /// flies the docking set (it has no barrier at the chief).
    fn validate_task(&self) -> Result<(), ScenarioError> {
        let bad = |field: &'static str, value: String, rule: &str| {
            Err(ScenarioError::Range {
                field,
                value,
                rule: rule.to_string(),
            })
        };
        match self.mission.task {
            Task::Inspection if self.rta.set == "docking" => bad(
                "rta.set",
                "\"docking\"".into(),
                "the docking set has no chief barrier; it flies only with mission.task = \"docking\"",
            ),
            Task::Inspection => Ok(()),
            Task::Docking => {
                if !["docking", "off"].contains(&self.rta.set.as_str()) {
                    return bad(
                        "rta.set",
                        format!("{:?}", self.rta.set),
                        "mission.task = \"docking\" flies the \"docking\" set or \"off\": the inspection sets keep the deputy out of the chief's crash radius",
                    );
                }
                if self.agents.count > 1 {
                    return bad(
                        "agents.count",
                        self.agents.count.to_string(),
                        "mission.task = \"docking\" flies one deputy: the chief has one port",
                    );
                }
                if matches!(
                    self.agents.controller,
                    ControllerKind::Baseline | ControllerKind::Nmt
                ) {
                    return bad(
                        "agents.controller",
                        self.agents.controller.to_string(),
                        "mission.task = \"docking\" flies nncs (a docking policy), none or adversarial; baseline and nmt are inspection controllers",
                    );
                }
                Ok(())
            }
        }
    }

    /// Reject values outside their physical or useful range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let m = &self.mission;
        check(
            "mission.max_time_s",
            m.max_time_s,
            m.max_time_s > 0.0 && m.max_time_s <= 1e7,
            "must be in (0, 1e7] s",
        )?;
        check(
            "mission.dt_s",
            m.dt_s,
            m.dt_s > 0.0 && m.dt_s <= 100.0,
            "must be in (0, 100] s",
        )?;
        check(
            "mission.coverage_target",
            m.coverage_target,
            m.coverage_target > 0.0 && m.coverage_target <= 1.0,
            "must be a fraction in (0, 1]",
        )?;
        positive!("mission.status_period_s", m.status_period_s);
        let c = &self.clock;
        check(
            "clock.factor",
            c.factor,
            c.factor > 0.0 && c.factor <= 1e6,
            "must be in (0, 1e6]",
        )?;
        if let Some(p) = c.lockstep_pace {
            check(
                "clock.lockstep_pace",
                p,
                p > 0.0 && p <= 1e6,
                "must be in (0, 1e6] mission s per wall s",
            )?;
        }
        check(
            "clock.lockstep_timeout_ms",
            c.lockstep_timeout_ms as f64,
            (1..=600_000).contains(&c.lockstep_timeout_ms),
            "must be in [1, 600000] ms",
        )?;
        check(
            "clock.join_timeout_s",
            c.join_timeout_s,
            (0.0..=1e7).contains(&c.join_timeout_s),
            "must be in [0, 1e7] s",
        )?;
        check(
            "clock.hold_ticks",
            c.hold_ticks as f64,
            c.hold_ticks <= 100,
            "must be in [0, 100] ticks",
        )?;
        let d = &self.dynamics;
        check(
            "dynamics.mean_motion_radps",
            d.mean_motion_radps,
            d.mean_motion_radps > 1e-5 && d.mean_motion_radps < 1.2e-3,
            "must be in (1e-5, 1.2e-3) rad/s (an orbit above Earth's surface)",
        )?;
        check(
            "dynamics.inclination_deg",
            d.inclination_deg,
            (0.0..=180.0).contains(&d.inclination_deg),
            "must be in [0, 180] deg",
        )?;
        check(
            "dynamics.integrator_step_s",
            d.integrator_step_s,
            d.integrator_step_s > 0.0 && d.integrator_step_s <= 1.0,
            "must be in (0, 1] s (RK4 for J2)",
        )?;
        check(
            "dynamics.attitude_step_s",
            d.attitude_step_s,
            d.attitude_step_s > 0.0 && d.attitude_step_s <= 1.0,
            "must be in (0, 1] s",
        )?;
        let s = &self.deputy;
        positive!("deputy.mass_kg", s.mass_kg);
        positive!("deputy.thrust_max_n", s.thrust_max_n);
        check(
            "deputy.thrust_latency_ticks",
            f64::from(s.thrust_latency_ticks),
            s.thrust_latency_ticks <= 10,
            "must be in [0, 10] ticks",
        )?;
        for v in s.inertia_kgm2 {
            positive!("deputy.inertia_kgm2", v);
        }
        positive!("deputy.torque_max_nm", s.torque_max_nm);
        positive!("deputy.wheel_inertia_kgm2", s.wheel_inertia_kgm2);
        positive!("deputy.wheel_speed_max_radps", s.wheel_speed_max_radps);
        positive!("deputy.wheel_accel_max_radps2", s.wheel_accel_max_radps2);
        positive!("deputy.body_rate_max_radps", s.body_rate_max_radps);
        positive!("deputy.isp_s", s.isp_s);
        let ch = &self.chief;
        check(
            "chief.rate_radps",
            ch.rate_radps,
            (0.0..=0.5).contains(&ch.rate_radps),
            "must be in [0, 0.5] rad/s",
        )?;
        for v in ch.inertia_kgm2 {
            positive!("chief.inertia_kgm2", v);
        }
        if let Some(t) = self.sun.theta0_rad {
            check(
                "sun.theta0_rad",
                t,
                (0.0..std::f64::consts::TAU).contains(&t),
                "must be in [0, 2π) rad",
            )?;
        }
        let i = &self.inspection;
        check(
            "inspection.points",
            i.points as f64,
            (1..=u16::MAX as usize).contains(&i.points),
            "must be in [1, 65535]",
        )?;
        positive!("inspection.sphere_radius_m", i.sphere_radius_m);
        check(
            "inspection.fov_deg",
            i.fov_deg,
            i.fov_deg > 0.0 && i.fov_deg < 180.0,
            "must be in (0, 180) deg",
        )?;
        let se = &self.sensors;
        non_negative!("sensors.position_sigma_m", se.position_sigma_m);
        non_negative!("sensors.velocity_sigma_mps", se.velocity_sigma_mps);
        non_negative!("sensors.attitude_sigma_rad", se.attitude_sigma_rad);
        non_negative!("sensors.rate_sigma_radps", se.rate_sigma_radps);
        non_negative!("sensors.sun_sigma_rad", se.sun_sigma_rad);
        non_negative!("sensors.neighbor_range_m", se.neighbor_range_m);
        non_negative!(
            "sensors.neighbor_position_sigma_m",
            se.neighbor_position_sigma_m
        );
        non_negative!(
            "sensors.neighbor_velocity_sigma_mps",
            se.neighbor_velocity_sigma_mps
        );
        positive!("safety.chief_collision_m", self.safety.chief_collision_m);
        positive!("safety.deputy_collision_m", self.safety.deputy_collision_m);
        check(
            "safety.keep_out_m",
            self.safety.keep_out_m,
            self.safety.keep_out_m >= self.safety.chief_collision_m,
            "must be ≥ safety.chief_collision_m",
        )?;
        let ini = &self.initial;
        positive!("initial.radius_min_m", ini.radius_min_m);
        check(
            "initial.radius_max_m",
            ini.radius_max_m,
            ini.radius_max_m >= ini.radius_min_m && ini.radius_max_m <= 1e5,
            "must be ≥ initial.radius_min_m and ≤ 1e5 m",
        )?;
        non_negative!("initial.speed_max_mps", ini.speed_max_mps);
        let mut ids = std::collections::BTreeSet::new();
        for d in &ini.deputy {
            check(
                "initial.deputy.id",
                d.id as f64,
                d.id >= 1 && ids.insert(d.id),
                "must be ≥ 1 and unique",
            )?;
            for v in d.state {
                check(
                    "initial.deputy.state",
                    v,
                    v.is_finite(),
                    "must be six finite numbers [x,y,z,vx,vy,vz]",
                )?;
            }
        }
        let a = &self.agents;
        check(
            "agents.count",
            a.count as f64,
            a.count <= 256,
            "must be in [0, 256]",
        )?;
        positive!("agents.telemetry_period_s", a.telemetry_period_s);
        positive!("agents.fleet_period_s", a.fleet_period_s);
        check(
            "agents.plant_lost_exit_s",
            a.plant_lost_exit_s,
            a.plant_lost_exit_s > 0.0 && a.plant_lost_exit_s <= 1e7,
            "must be in (0, 1e7] s",
        )?;
        check(
            "agents.ground_lost_park_s",
            a.ground_lost_park_s,
            a.ground_lost_park_s >= 0.0 && a.ground_lost_park_s <= 1e9,
            "must be in [0, 1e9] s",
        )?;
        check(
            "agents.fleet_delay_ticks",
            a.fleet_delay_ticks as f64,
            a.fleet_delay_ticks <= 100_000,
            "must be ≤ 100000",
        )?;
        for (i, f) in self.faults.iter().enumerate() {
            if let Err(e) = f.check() {
                return Err(ScenarioError::Fault {
                    field: format!("faults[{i}]"),
                    value: f.target.to_string(),
                    rule: e,
                });
            }
        }
        for (i, c) in self.commands.iter().enumerate() {
            if let Err(e) = c.check(self.agents.count) {
                return Err(ScenarioError::Fault {
                    field: format!("commands[{i}]"),
                    value: format!("deputy {}", c.deputy),
                    rule: e,
                });
            }
        }
        let l = &self.links;
        check(
            "links.heartbeat_period_s",
            l.heartbeat_period_s,
            (0.01..=60.0).contains(&l.heartbeat_period_s),
            "must be in [0.01, 60] s",
        )?;
        check(
            "links.degraded_after_s",
            l.degraded_after_s,
            l.degraded_after_s > l.heartbeat_period_s && l.degraded_after_s <= 1e6,
            "must exceed links.heartbeat_period_s (and be ≤ 1e6 s)",
        )?;
        check(
            "links.lost_after_s",
            l.lost_after_s,
            l.lost_after_s > l.degraded_after_s && l.lost_after_s <= 1e6,
            "must exceed links.degraded_after_s (and be ≤ 1e6 s)",
        )?;
        check(
            "links.degraded_loss",
            l.degraded_loss,
            l.degraded_loss > 0.0 && l.degraded_loss < 1.0,
            "must be in (0, 1)",
        )?;
        check(
            "links.buffer_records",
            l.buffer_records as f64,
            (1..=10_000_000).contains(&l.buffer_records),
            "must be in [1, 10000000]",
        )?;
        check(
            "links.command_resend_s",
            l.command_resend_s,
            (0.05..=60.0).contains(&l.command_resend_s),
            "must be in [0.05, 60] s",
        )?;
        let g = &self.guidance;
        check(
            "guidance.viewpoint_radius_m",
            g.viewpoint_radius_m,
            g.viewpoint_radius_m > self.safety.chief_collision_m,
            "must exceed safety.chief_collision_m",
        )?;
        check(
            "guidance.hop_time_s",
            g.hop_time_s,
            g.hop_time_s >= 10.0
                && g.hop_time_s * self.dynamics.mean_motion_radps < std::f64::consts::PI * 0.9,
            "must be ≥ 10 s and below 0.9·π/n (the cross-track CW transfer is singular at π/n)",
        )?;
        check(
            "guidance.max_hop_angle_deg",
            g.max_hop_angle_deg,
            g.max_hop_angle_deg > 0.0 && g.max_hop_angle_deg <= 180.0,
            "must be in (0, 180] deg",
        )?;
        non_negative!("guidance.min_pass_distance_m", g.min_pass_distance_m);
        non_negative!("guidance.deadband_mps", g.deadband_mps);
        positive!("guidance.pointing_gain_per_s", g.pointing_gain_per_s);
        let tp = &self.thermal_power;
        positive!("thermal_power.heat_capacity_jpk", tp.heat_capacity_jpk);
        positive!("thermal_power.face_area_m2", tp.face_area_m2);
        check(
            "thermal_power.absorptivity",
            tp.absorptivity,
            (0.0..=1.0).contains(&tp.absorptivity),
            "must be in [0, 1]",
        )?;
        check(
            "thermal_power.emissivity",
            tp.emissivity,
            tp.emissivity > 0.0 && tp.emissivity <= 1.0,
            "must be in (0, 1]",
        )?;
        non_negative!("thermal_power.internal_heat_w", tp.internal_heat_w);
        non_negative!("thermal_power.space_temperature_k", tp.space_temperature_k);
        positive!(
            "thermal_power.initial_temperature_k",
            tp.initial_temperature_k
        );
        positive!("thermal_power.battery_capacity_j", tp.battery_capacity_j);
        check(
            "thermal_power.initial_charge",
            tp.initial_charge,
            (0.0..=1.0).contains(&tp.initial_charge),
            "must be a fraction in [0, 1]",
        )?;
        non_negative!("thermal_power.panel_peak_w", tp.panel_peak_w);
        non_negative!("thermal_power.load_w", tp.load_w);
        if !["multi", "inspection-1v1", "docking", "off"].contains(&self.rta.set.as_str()) {
            return Err(ScenarioError::Range {
                field: "rta.set",
                value: format!("{:?}", self.rta.set),
                rule: "must be one of \"multi\", \"inspection-1v1\", \"docking\", \"off\""
                    .to_string(),
            });
        }
        self.validate_task()?;
        check(
            "rta.fuel_budget_mps",
            self.rta.fuel_budget_mps,
            self.rta.fuel_budget_mps > 0.0 && self.rta.fuel_budget_mps <= 1e4,
            "must be in (0, 1e4] m/s",
        )?;
        positive!("guidance.rate_gain_per_s", g.rate_gain_per_s);
        Ok(())
    }
}
