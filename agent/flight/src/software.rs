//! One deputy's flight software, independent of transport: sensor message
//! in, filtered actuator command out. The deputy process (`halo-agent`)
//! and the in-process mission (`halo-mission`) both run exactly this.

use crate::controller::Controller;
use crate::knowledge::Knowledge;
use crate::navigation::{Navigation, ThrusterMonitor};
use crate::observation::{Observation, ObservationError};
use crate::policy::PolicySet;
use crate::safety;
use halo_proto::actuator::ActuatorCommand;
use halo_proto::command::{Answer, CommandBody, OverrideCommand, OverrideFlown, Refusal};
use halo_proto::fleet::{FleetMessage, RtaAdvert};
use halo_proto::journal::FswInput;
use halo_proto::sensors::Sensors;
use halo_proto::telemetry::{BindingConstraint, RtaEvent};
use halo_proto::{ControllerKind, DeputyId};
use halo_rta::{Decision, Rta};
use halo_rta::{Hardness, Peer};
use halo_world::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

mod journal;
pub use journal::JOURNAL_MAX_INPUTS;

/// What the RTA did over the run (written to `agent-<id>.json`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RtaStats {
    pub set: String,
    pub steps: u64,
    pub interventions: u64,
    pub fallbacks: u64,
    pub fuel_latched: bool,
    /// Ticks at which each constraint's own h was negative (sensed state).
    pub violations: BTreeMap<String, u64>,
    /// Ticks at which a soft constraint was relaxed (slack > 0).
    pub relaxed: BTreeMap<String, u64>,
    pub max_solve_time_us: f64,
    /// Per sensed neighbour: ticks it counted as cooperating (shared
    /// deputy–deputy condition) and ticks it did not (full condition).
    #[serde(default)]
    pub cooperative_ticks: BTreeMap<u32, u64>,
    #[serde(default)]
    pub non_cooperative_ticks: BTreeMap<u32, u64>,
    /// Thrust directions the fault detection declared failed off ("-y", …).
    #[serde(default)]
    pub failed_thrust: Vec<String>,
}

#[derive(Debug)]
pub struct FlightSoftware {
    pub id: DeputyId,
    pub controller: Controller,
    pub knowledge: Knowledge,
    rta: Option<Rta>,
    sc: Scenario,
    nets: Option<PolicySet>,
    pub stats: RtaStats,
    /// Binding names of the last step, to emit events on change only.
    last_binding: Option<Vec<String>>,
    pub last_decision: Option<Decision>,
    cooperation_window_ticks: u64,
    /// Kalman filters on the own and neighbour states (identity with exact sensors).
    pub navigation: Navigation,
    /// Thrust commanded for the last `deputy.thrust_latency_ticks` + 1
    /// ticks, oldest first: the oldest is what the thrusters produced over
    /// the last tick (the navigation filter's input).
    thrust_sent_hill_n: std::collections::VecDeque<nalgebra::Vector3<f64>>,
    /// Thruster fault detection (declared failures go to the RTA).
    thrusters: ThrusterMonitor,
    /// One tick of the CWH transition, for the controller's prediction
    /// over the commands in flight.
    cwh: halo_physics::cwh::CwhStep,
    /// The operator's override, flown instead of the primary until released.
    pub overriding: Option<crate::overrides::Override>,
    /// The estimated position of the last tick (where an override starts).
    last_r_hill_m: Option<nalgebra::Vector3<f64>>,
    /// The controller it was built with (a journal's first line).
    started_with: ControllerKind,
    /// Every input taken so far, when journalling ([`FlightSoftware::keep_journal`]).
    journal: Option<Vec<FswInput>>,
    journal_full: bool,
}

/// Result of one control step.
pub struct StepOutput {
    pub command: ActuatorCommand,
    pub observation: Observation,
    /// An RTA event for the operator's timeline, when the filter's behaviour changed.
    pub event: Option<RtaEvent>,
}

fn base_name(row_name: &str) -> &str {
    row_name.split('(').next().unwrap_or(row_name)
}

/// Why flight software could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Rta(#[from] crate::safety::ScenarioRtaError),
    #[error(transparent)]
    Policy(#[from] crate::policy::PolicyError),
    #[error(transparent)]
    Controller(#[from] crate::controller::ControllerError),
    #[error("policy {policy:?} is a {policy_task} policy, but the mission's task (mission.task) is {task}; `halo policies` lists each set's task{hint}")]
    WrongTask {
        policy: String,
        policy_task: &'static str,
        task: &'static str,
        hint: &'static str,
    },
    #[error("policy {policy:?} flies at a {policy_step_s} s control step but the mission's step (mission.dt_s) is {mission_step_s} s")]
    StepMismatch {
        policy: String,
        policy_step_s: f64,
        mission_step_s: f64,
    },
}

/// Load the policy set a scenario names when its controller needs one.
pub fn load_nets(kind: ControllerKind, sc: &Scenario) -> Result<Option<PolicySet>, SetupError> {
    if kind != ControllerKind::Nncs {
        return Ok(None);
    }
    let set = PolicySet::load(&sc.agents.policy)?;
    check_step(&set, sc)?;
    Ok(Some(set))
}

/// A set flies only its own task, at its own control step.
fn check_step(set: &PolicySet, sc: &Scenario) -> Result<(), SetupError> {
    let task = sc.mission.task;
    if set.task() != task {
        return Err(SetupError::WrongTask {
            policy: set.name().to_string(),
            policy_task: set.task().as_str(),
            task: task.as_str(),
            hint: match task {
                halo_world::scenario::Task::Docking => {
                    " (`halo up --task docking` flies `docking`)"
                }
                halo_world::scenario::Task::Inspection => "",
            },
        });
    }
    let step = set.step_s();
    if (sc.mission.dt_s - step).abs() > 1e-12 {
        return Err(SetupError::StepMismatch {
            policy: set.name().to_string(),
            policy_step_s: step,
            mission_step_s: sc.mission.dt_s,
        });
    }
    Ok(())
}

impl FlightSoftware {
    /// Flight software for `controller`, loading the scenario's policy if
    /// the controller is `nncs`.
    pub fn new(
        id: DeputyId,
        controller: ControllerKind,
        sc: &Scenario,
    ) -> Result<Self, SetupError> {
        let nets = load_nets(controller, sc)?;
        Self::with_controller(
            id,
            Controller::with_policy(controller, sc, nets.as_ref())?,
            nets,
            sc,
        )
    }

    /// Flight software around a given controller (`nets`: the policy set
    /// kept for ground commands that switch to `nncs`).
    pub fn with_controller(
        id: DeputyId,
        controller: Controller,
        nets: Option<PolicySet>,
        sc: &Scenario,
    ) -> Result<Self, SetupError> {
        if let Some(n) = &nets {
            check_step(n, sc)?;
        }
        let mut rta = crate::safety::build_rta(sc)?;
        let fleet_every = ((sc.agents.fleet_period_s / sc.mission.dt_s).round() as u64).max(1);
        // A peer counts as cooperating while its fleet messages (advertising
        // its deputy barrier, and no fuel latch) keep coming.
        let cooperation_window_ticks = sc.agents.fleet_delay_ticks + 3 * fleet_every;
        if let Some(r) = rta.as_mut() {
            r.set_latch_handover_steps(cooperation_window_ticks);
        }
        Ok(Self {
            id,
            started_with: controller.kind,
            controller,
            nets,
            knowledge: Knowledge::new(id, sc.inspection.points, sc.agents.fleet_delay_ticks),
            stats: RtaStats {
                set: sc.rta.set.clone(),
                ..Default::default()
            },
            rta,
            sc: sc.clone(),
            last_binding: None,
            last_decision: None,
            cooperation_window_ticks,
            navigation: Navigation::new(
                sc.dynamics.mean_motion_radps,
                sc.mission.dt_s,
                sc.deputy.mass_kg,
                &sc.sensors,
            ),
            thrust_sent_hill_n: std::collections::VecDeque::new(),
            cwh: halo_physics::cwh::CwhStep::new(
                sc.dynamics.mean_motion_radps,
                sc.mission.dt_s,
                sc.deputy.mass_kg,
            ),
            thrusters: ThrusterMonitor::new(
                sc.dynamics.mean_motion_radps,
                sc.mission.dt_s,
                sc.deputy.mass_kg,
                sc.sensors.position_sigma_m,
                sc.sensors.velocity_sigma_mps,
            ),
            overriding: None,
            last_r_hill_m: None,
            journal: None,
            journal_full: false,
        })
    }

    /// What the RTA did on the tick just flown (`tick`, at `t_s`), as an
    /// override's answer: unmodified when no RTA flies.
    pub fn override_flown(&self, tick: u64, t_s: f64) -> OverrideFlown {
        let d = self.last_decision.as_ref().filter(|_| self.rta.is_some());
        OverrideFlown {
            tick,
            t_s,
            modified: d.is_some_and(|d| d.intervened),
            correction_n: d.map_or(0.0, |d| d.deviation_n),
            binding: d.map_or_else(Vec::new, |d| {
                d.binding
                    .iter()
                    .map(|b| BindingConstraint {
                        name: b.name.clone(),
                        h: b.h,
                        slack: b.slack,
                    })
                    .collect()
            }),
            fallback: d.and_then(|d| d.fallback.clone()),
        }
    }

    /// What flies, in words: the policy set's name, or the controller's.
    pub fn policy(&self) -> String {
        match (&self.controller.kind, &self.nets) {
            (ControllerKind::Nncs, Some(n)) => n.name().to_string(),
            (k, _) => k.to_string(),
        }
    }

    pub fn rta(&self) -> Option<&Rta> {
        self.rta.as_ref()
    }

    /// One control tick.
    pub fn step(&mut self, msg: &Sensors) -> Result<StepOutput, ObservationError> {
        self.journal_input(|| FswInput::Step(Box::new(msg.clone())));
        let mut obs = Observation::try_from(msg)?;
        // Act on estimates, not on raw measurements.
        let applied =
            if self.thrust_sent_hill_n.len() > self.sc.deputy.thrust_latency_ticks as usize {
                self.thrust_sent_hill_n.pop_front().unwrap_or_default()
            } else {
                nalgebra::Vector3::zeros()
            };
        // Thruster fault detection on the raw measurement; the navigation
        // filter's input is then only the thrust that can have acted.
        let z = halo_physics::cwh::state6(&obs.r_hill_m, &obs.v_hill_mps);
        if self.thrusters.observe(obs.tick, &z, &applied) {
            let failed = self.thrusters.failed();
            tracing::warn!(deputy = %self.id, t_s = obs.t_s, failed = ?failed.names(), "thruster failed off (commanded thrust had no effect); flying on the others");
            if let Some(rta) = self.rta.as_mut() {
                rta.set_failed_thrust(failed);
            }
            self.navigation.reset_own();
            self.stats.failed_thrust = failed.names().into_iter().map(String::from).collect();
        }
        let applied = self.thrusters.failed().mask(&applied);
        self.navigation.estimate(&mut obs, &applied);
        self.knowledge.advance(obs.tick);
        if let Err(e) = self.knowledge.apply_own(&msg.new_points) {
            tracing::warn!(deputy = %self.id, error = %e, "camera report ignored");
        }
        // With a thrust latency the controller picks its thrust for the
        // state it will act from: the estimate carried over the commands
        // still in flight (what can fire of them). Without it, a controller
        // that corrects toward a velocity (the baseline's transfers, NMT)
        // commands the same correction again every tick until the first
        // one lands, and overshoots.
        let cmd = if self.thrust_sent_hill_n.is_empty() {
            self.controller.command(&obs, &self.knowledge)
        } else {
            let failed = self.thrusters.failed();
            let in_flight: Vec<_> = self
                .thrust_sent_hill_n
                .iter()
                .map(|u| failed.mask(u))
                .collect();
            let ahead = obs.ahead(&self.cwh, self.sc.dynamics.mean_motion_radps, &in_flight);
            self.controller.command_ahead(&obs, &ahead, &self.knowledge)
        };
        // The operator's override flies instead of the primary (through the
        // RTA all the same); the camera keeps pointing.
        let cmd = match self.overriding.as_mut() {
            Some(o) => crate::controller::Command {
                thrust_hill_n: o.thrust(
                    &obs.r_hill_m,
                    &obs.v_hill_mps,
                    self.sc.dynamics.mean_motion_radps,
                    self.sc.deputy.mass_kg,
                    self.sc.deputy.thrust_max_n,
                    obs.dt_s,
                ),
                torque_body_nm: cmd.torque_body_nm,
            },
            None => cmd,
        };
        self.last_r_hill_m = Some(obs.r_hill_m);
        let mut thrust = cmd.thrust_hill_n;
        let mut torque = cmd.torque_body_nm;
        let mut event = None;
        if let Some(rta) = self.rta.as_mut() {
            let peers = obs
                .neighbors
                .iter()
                .map(|n| {
                    let (sigma_r_m, sigma_v_mps) = self.navigation.peer_sigma(n.id);
                    Peer {
                        id: n.id.0,
                        r_hill_m: n.r_hill_m,
                        v_hill_mps: n.v_hill_mps,
                        cooperative: self.knowledge.cooperates(
                            n.id,
                            obs.tick,
                            self.cooperation_window_ticks,
                        ),
                        sigma_r_m,
                        sigma_v_mps,
                    }
                })
                .collect::<Vec<Peer>>();
            for p in &peers {
                let m = if p.cooperative {
                    &mut self.stats.cooperative_ticks
                } else {
                    &mut self.stats.non_cooperative_ticks
                };
                *m.entry(p.id).or_default() += 1;
            }
            let (sigma_r, sigma_v) = self.navigation.own_sigma();
            let state = safety::rta_state(&obs, peers, self.sc.deputy.wheel_inertia_kgm2)
                .with_uncertainty(sigma_r, sigma_v);
            let mut d = rta.filter(&state, &cmd.thrust_hill_n).clone();
            thrust = nalgebra::Vector3::from(d.u_act);
            if rta.has_torque_constraints() {
                let td = rta.filter_torque(&state, &cmd.torque_body_nm).clone();
                torque = nalgebra::Vector3::from(td.u_act);
                // One decision record for the operator: thrust and torque reasons together.
                d.intervened |= td.intervened;
                d.binding.extend(td.binding);
                d.slack_used += td.slack_used;
                d.solve_time_us += td.solve_time_us;
                if d.fallback.is_none() {
                    d.fallback = td.fallback;
                }
            }
            let st = &mut self.stats;
            st.steps += 1;
            st.max_solve_time_us = st.max_solve_time_us.max(d.solve_time_us);
            st.fuel_latched = rta.fuel_latched();
            if d.intervened {
                st.interventions += 1;
            }
            if d.fallback.is_some() {
                st.fallbacks += 1;
            }
            for r in rta.rows().iter().chain(rta.torque_rows()) {
                if r.phi < 0.0 {
                    let name = rta.constraint_names()[r.constraint];
                    *st.violations.entry(name.to_string()).or_default() += 1;
                }
            }
            for b in d.binding.iter().filter(|b| b.slack > 1e-9) {
                *st.relaxed
                    .entry(base_name(&b.name).to_string())
                    .or_default() += 1;
            }
            let names = if d.intervened {
                Some(d.binding_names())
            } else {
                None
            };
            if names != self.last_binding {
                event = Some(RtaEvent {
                    deputy: self.id,
                    tick: obs.tick,
                    t_s: obs.t_s,
                    intervened: d.intervened,
                    binding: d
                        .binding
                        .iter()
                        .map(|b| BindingConstraint {
                            name: b.name.clone(),
                            h: b.h,
                            slack: b.slack,
                        })
                        .collect(),
                    u_des_n: d.u_des,
                    u_act_n: d.u_act,
                    fallback: d.fallback.clone(),
                    solve_time_us: d.solve_time_us,
                });
                if d.intervened {
                    tracing::info!(deputy = %self.id, t_s = obs.t_s, binding = ?d.binding_names(), fallback = ?d.fallback, "RTA intervened");
                }
                self.last_binding = names;
            }
            self.last_decision = Some(d);
        }
        self.thrust_sent_hill_n.push_back(thrust);
        Ok(StepOutput {
            command: ActuatorCommand::new(self.id, obs.tick, thrust.into(), torque.into()),
            observation: obs,
            event,
        })
    }

    /// The fleet message for this tick.
    pub fn fleet_message(&self, tick: u64) -> FleetMessage {
        FleetMessage {
            from: self.id,
            tick,
            intent: self.controller.intent(),
            seen_points: self.knowledge.seen_indices(),
            rta: self.rta.as_ref().map(|r| RtaAdvert {
                set: r.set_name().to_string(),
                deputy_barrier: r.is_enabled("deputy_collision"),
                fuel_latched: r.fuel_latched(),
                fallback: self
                    .last_decision
                    .as_ref()
                    .is_some_and(|d| d.fallback.is_some()),
            }),
        }
    }

    /// Park on the RTA's passively safe orbit (the ground has been out of
    /// reach too long); `false` without an RTA, which has no parking orbit.
    pub fn park(&mut self) -> bool {
        self.journal_input(|| FswInput::Park);
        self.rta_park()
    }

    /// [`FlightSoftware::park`] as a part of a command (journalled as the command).
    fn rta_park(&mut self) -> bool {
        match self.rta.as_mut() {
            Some(r) => {
                r.park();
                true
            }
            None => false,
        }
    }

    /// Leave a parking [`FlightSoftware::park`] asked for; `false` if there
    /// was none (or the fuel limit latched it).
    pub fn unpark(&mut self) -> bool {
        self.journal_input(|| FswInput::Unpark);
        self.rta_unpark()
    }

    fn rta_unpark(&mut self) -> bool {
        self.rta.as_mut().is_some_and(|r| r.unpark())
    }

    /// Apply a ground command. `Ok` carries the answer of a query (the RTA
    /// configuration for `RtaShow`); `Err` the reason it was refused
    /// (nothing changed).
    pub fn apply(&mut self, body: &CommandBody) -> Result<Option<Answer>, Refusal> {
        if !body.is_query() {
            self.journal_input(|| FswInput::Apply(body.clone()));
        }
        match body {
            CommandBody::SetController(kind) => {
                tracing::info!(deputy = %self.id, from = %self.controller.kind, to = %kind, "controller switched by ground");
                let unavailable = |e: &dyn std::fmt::Display| Refusal::ControllerUnavailable {
                    controller: *kind,
                    reason: e.to_string(),
                };
                if *kind == ControllerKind::Nncs && self.nets.is_none() {
                    self.nets = load_nets(*kind, &self.sc).map_err(|e| unavailable(&e))?;
                }
                self.controller = Controller::with_policy(*kind, &self.sc, self.nets.as_ref())
                    .map_err(|e| unavailable(&e))?;
                Ok(None)
            }
            CommandBody::RtaSetEnabled {
                constraint,
                enabled,
            } => {
                let rta = self.rta_mut()?;
                rta.set_enabled(constraint, *enabled)
                    .map_err(|e| safety::refusal(rta, e))?;
                Ok(None)
            }
            CommandBody::RtaSetParam {
                constraint,
                param,
                value,
            } => {
                let rta = self.rta_mut()?;
                rta.set_param(constraint, param, *value)
                    .map_err(|e| safety::refusal(rta, e))?;
                Ok(None)
            }
            CommandBody::RtaSetPriority { order } => {
                let rta = self.rta_mut()?;
                rta.set_priority(order)
                    .map_err(|e| safety::refusal(rta, e))?;
                Ok(None)
            }
            CommandBody::RtaShow => Ok(Some(Answer::RtaConfig(safety::report(self.rta_mut()?)))),
            CommandBody::SetPolicy { name } => {
                let unavailable = |e: &dyn std::fmt::Display| Refusal::PolicyUnavailable {
                    name: name.clone(),
                    reason: e.to_string(),
                };
                let nets = PolicySet::load(name).map_err(|e| unavailable(&e))?;
                check_step(&nets, &self.sc).map_err(|e| unavailable(&e))?;
                let controller =
                    Controller::with_policy(ControllerKind::Nncs, &self.sc, Some(&nets))
                        .map_err(|e| unavailable(&e))?;
                tracing::info!(deputy = %self.id, from = %self.policy(), to = %nets.name(), "policy switched by ground");
                self.sc.agents.policy = name.clone();
                self.controller = controller;
                self.nets = Some(nets);
                Ok(None)
            }
            CommandBody::Override(o) => {
                let r = self.override_start()?;
                let started = crate::overrides::Override::start(*o, &r)?;
                // A park is the RTA's orbit: without an RTA there is none.
                if *o == OverrideCommand::Park && !self.rta_park() {
                    return Err(Refusal::RtaOff);
                }
                if let Some(prev) = self.overriding.take() {
                    if prev.command == OverrideCommand::Park && *o != OverrideCommand::Park {
                        self.rta_unpark();
                    }
                }
                tracing::info!(deputy = %self.id, command = %o, "operator override");
                self.overriding = Some(started);
                Ok(None)
            }
            CommandBody::FlyPlan {
                waypoints,
                arrive_m,
            } => {
                let r = self.override_start()?;
                let started = crate::overrides::Override::plan(waypoints, *arrive_m, &r)?;
                if let Some(prev) = self.overriding.take() {
                    if prev.command == OverrideCommand::Park {
                        self.rta_unpark();
                    }
                }
                tracing::info!(deputy = %self.id, waypoints = waypoints.len(), "operator plan");
                self.overriding = Some(started);
                Ok(None)
            }
            CommandBody::Release => {
                let Some(prev) = self.overriding.take() else {
                    return Err(Refusal::NothingToRelease);
                };
                if prev.command == OverrideCommand::Park {
                    self.rta_unpark();
                }
                // The deputy's own primary, planning afresh from here.
                self.controller =
                    Controller::with_policy(self.controller.kind, &self.sc, self.nets.as_ref())
                        .map_err(|e| Refusal::ControllerUnavailable {
                            controller: self.controller.kind,
                            reason: e.to_string(),
                        })?;
                tracing::info!(deputy = %self.id, override = %prev.command, "override released");
                Ok(None)
            }
            // The deputy process answers it: it holds the telemetry.
            CommandBody::Snapshot => Err(Refusal::Unsupported {
                reason: "a snapshot is answered by the deputy process, not its flight software"
                    .into(),
            }),
            CommandBody::Journal => match self.journal() {
                Some(j) => Ok(Some(Answer::Journal(Box::new(j)))),
                None => Err(Refusal::Unsupported {
                    reason: if self.journal_full {
                        format!("its journal filled up ({JOURNAL_MAX_INPUTS} inputs); it keeps one again once restarted")
                    } else {
                        "this flight software keeps no journal".into()
                    },
                }),
            },
        }
    }

    /// Where an override starts: the last tick's estimated position.
    fn override_start(&self) -> Result<nalgebra::Vector3<f64>, Refusal> {
        self.last_r_hill_m.ok_or_else(|| Refusal::BadOverride {
            reason: "the deputy has not flown a tick yet: no state to start from".into(),
        })
    }

    fn rta_mut(&mut self) -> Result<&mut Rta, Refusal> {
        self.rta.as_mut().ok_or(Refusal::RtaOff)
    }

    /// Hard-constraint violations so far (should stay zero).
    pub fn hard_violations(&self) -> u64 {
        let Some(rta) = &self.rta else { return 0 };
        rta.help()
            .iter()
            .filter(|(_, h, _, _)| *h == Hardness::Hard)
            .map(|(n, _, _, _)| self.stats.violations.get(*n).copied().unwrap_or(0))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_docking_deputy_flies_its_docking_policy_and_refuses_what_cannot_dock() {
        let sc = halo_world::scenario::Task::Docking.preset(&[]).unwrap();
        let mut fsw = FlightSoftware::new(DeputyId(1), ControllerKind::Nncs, &sc).unwrap();
        assert_eq!(fsw.policy(), "docking");
        assert_eq!(fsw.rta().map(|r| r.set_name()), Some("docking"));
        let e = fsw
            .apply(&CommandBody::SetController(ControllerKind::Baseline))
            .unwrap_err();
        assert!(e.to_string().contains("cannot fly mission.task"), "{e}");
        let e = fsw
            .apply(&CommandBody::SetPolicy {
                name: "balanced".into(),
            })
            .unwrap_err();
        assert!(e.to_string().contains("mission.task"), "{e}");
        assert_eq!(fsw.policy(), "docking", "a refusal changes nothing");
        fsw.apply(&CommandBody::SetController(ControllerKind::None))
            .unwrap();
        // And the docking policy is refused on an inspection, with the reason.
        let mut sc = Scenario::default();
        sc.agents.policy = "docking".into();
        let e = FlightSoftware::new(DeputyId(1), ControllerKind::Nncs, &sc).unwrap_err();
        assert!(
            matches!(
                &e,
                SetupError::WrongTask {
                    task: "inspection",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn ground_commands_retune_the_rta_in_flight_and_bad_ones_are_refused_with_a_reason() {
        let sc = Scenario::default();
        let mut fsw = FlightSoftware::new(DeputyId(1), ControllerKind::Baseline, &sc).unwrap();
        let set = |c: &str, p: &str, v: f64| CommandBody::RtaSetParam {
            constraint: c.into(),
            param: p.into(),
            value: v,
        };
        fsw.apply(&set("speed_limit", "v0_mps", 0.5)).unwrap();
        let v0 = fsw
            .rta()
            .unwrap()
            .params("speed_limit")
            .unwrap()
            .iter()
            .find(|p| p.name == "v0_mps")
            .unwrap()
            .value;
        assert_eq!(v0, 0.5);
        let err = fsw.apply(&set("speed_limit", "v0_mps", 99.0)).unwrap_err();
        assert!(
            matches!(&err, Refusal::OutOfRange { param, kept, min, max, .. }
                if param == "v0_mps" && *kept == 0.5 && *min == 0.0 && *max == 10.0),
            "{err:?}"
        );
        assert!(err.to_string().contains("keeping 0.5"), "{err}");
        let err = fsw.apply(&set("speed_limit", "v9", 1.0)).unwrap_err();
        assert!(
            matches!(&err, Refusal::UnknownParameter { known, .. } if known.contains(&"v1_per_s".to_string())),
            "{err:?}"
        );
        let err = fsw
            .apply(&CommandBody::RtaSetEnabled {
                constraint: "deputy_collision".into(),
                enabled: false,
            })
            .unwrap_err();
        assert_eq!(
            err,
            Refusal::HardConstraint {
                constraint: "deputy_collision".into()
            }
        );
        assert!(err.to_string().contains("hard"), "{err}");
        fsw.apply(&CommandBody::RtaSetEnabled {
            constraint: "sun_keep_out".into(),
            enabled: false,
        })
        .unwrap();
        assert!(matches!(
            fsw.apply(&CommandBody::RtaSetPriority {
                order: vec!["speed_limit".into()]
            }),
            Err(Refusal::BadPriority { .. })
        ));
        fsw.apply(&CommandBody::SetController(ControllerKind::None))
            .unwrap();
        assert_eq!(fsw.controller.kind, ControllerKind::None);
        // The configuration report shows every change.
        let Some(Answer::RtaConfig(shown)) = fsw.apply(&CommandBody::RtaShow).unwrap() else {
            panic!("RtaShow answers with the configuration");
        };
        let find = |n: &str| shown.constraints.iter().find(|c| c.name == n).unwrap();
        assert_eq!(shown.set, "multi");
        assert!(!find("sun_keep_out").enabled);
        assert!(find("deputy_collision").hard);
        assert!(find("deputy_collision").help.contains("neighbour"));
        let v0 = find("speed_limit")
            .params
            .iter()
            .find(|p| p.name == "v0_mps")
            .unwrap();
        assert_eq!((v0.value, v0.default, v0.unit.as_str()), (0.5, 0.2, "m/s"));
        // An RTA-less deputy refuses RTA commands with the reason.
        let mut sc = Scenario::default();
        sc.rta.set = "off".into();
        let mut off = FlightSoftware::new(DeputyId(2), ControllerKind::Baseline, &sc).unwrap();
        assert_eq!(off.apply(&CommandBody::RtaShow), Err(Refusal::RtaOff));
    }
}
