//! # halo in-process mission
//!
//! The whole mission in one process, without zenoh: the same world, the
//! same flight software, the same lockstep rules
//! ([`halo_world::lockstep`]) and the same fleet-message schedule as a
//! lockstep run over the plant bus and the radio, so the two agree bit for
//! bit (a test checks it). Evaluation, training and tests fly missions
//! here; it takes milliseconds per simulated minute.
//!
//! **Fault hook.** Every message of a tick passes a [`Hook`], which may
//! deliver it, replace it, drop it or delay it by whole ticks; between
//! ticks it may remove a deputy (its process dies: its spacecraft drifts
//! on and is marked lost) or start it again (fresh flight software takes
//! the spacecraft back). That is the exact, fast half of fault-injection
//! testing, after copper-rs's per-step simulation override; [`Faults`] is a
//! ready-made schedule of the common faults.
//!
//! Delays model latency: a message delayed by k ticks reaches its receiver
//! at the start of tick t + k. An actuator command is applied in the tick
//! it arrives, whatever tick it answered (counted in
//! [`InProcessRun::stale_commands`] when they differ); the plant-bus
//! server, which cannot wait for late commands in lockstep, drops them
//! instead.

pub mod coa;
mod faults;
pub mod montecarlo;

pub use faults::Faults;

use halo_flight::policy::PolicySet;
use halo_flight::software::{load_nets, RtaStats, SetupError};
use halo_flight::{Controller, FlightSoftware};
use halo_proto::actuator::ActuatorCommand;
use halo_proto::fleet::FleetMessage;
use halo_proto::sensors::Sensors;
use halo_proto::sim::EndReason;
use halo_proto::DeputyId;
use halo_world::lockstep::Lockstep;
use halo_world::scenario::Scenario;
use halo_world::world::{Breaches, DeputyReport, World};
use std::collections::BTreeMap;

/// What becomes of one message.
#[derive(Debug, Clone, PartialEq)]
pub enum Fate<M> {
    /// Deliver it now (possibly changed).
    Deliver(M),
    /// Lose it.
    Drop,
    /// Deliver it at the start of the tick `ticks` from now (0: now).
    Delay { ticks: u64, msg: M },
}

/// Changes to the fleet a hook asks for between ticks.
#[derive(Debug, Default)]
pub struct Roster {
    remove: Vec<DeputyId>,
    start: Vec<DeputyId>,
}

impl Roster {
    /// Kill a deputy's process: its flight software is gone, its
    /// spacecraft is marked lost and drifts on, still sensed by the others.
    pub fn remove(&mut self, id: DeputyId) {
        self.remove.push(id);
    }

    /// Start a deputy's process (again): it is admitted between ticks with
    /// fresh flight software and takes its spacecraft back (or gets a new
    /// one if the id never flew).
    pub fn start(&mut self, id: DeputyId) {
        self.start.push(id);
    }
}

/// The per-tick override of an in-process mission. Every method has a
/// default that changes nothing.
pub trait Hook {
    /// Before tick `tick`: remove or start deputies.
    fn before_tick(&mut self, _tick: u64, _roster: &mut Roster) {}
    /// The plant bus, dynamics → deputy.
    fn sensors(&mut self, _tick: u64, msg: Sensors) -> Fate<Sensors> {
        Fate::Deliver(msg)
    }
    /// The plant bus, deputy → dynamics (replace it to fail an actuator).
    fn actuator(&mut self, _tick: u64, cmd: ActuatorCommand) -> Fate<ActuatorCommand> {
        Fate::Deliver(cmd)
    }
    /// The radio, deputy `msg.from` → deputy `to`.
    fn fleet(&mut self, _tick: u64, _to: DeputyId, msg: FleetMessage) -> Fate<FleetMessage> {
        Fate::Deliver(msg)
    }
}

/// No faults.
impl Hook for () {}

/// A hook lent to a mission (read its counters after the run).
impl<H: Hook + ?Sized> Hook for &mut H {
    fn before_tick(&mut self, tick: u64, roster: &mut Roster) {
        (**self).before_tick(tick, roster)
    }
    fn sensors(&mut self, tick: u64, msg: Sensors) -> Fate<Sensors> {
        (**self).sensors(tick, msg)
    }
    fn actuator(&mut self, tick: u64, cmd: ActuatorCommand) -> Fate<ActuatorCommand> {
        (**self).actuator(tick, cmd)
    }
    fn fleet(&mut self, tick: u64, to: DeputyId, msg: FleetMessage) -> Fate<FleetMessage> {
        (**self).fleet(tick, to, msg)
    }
}

#[derive(Debug, Clone)]
pub struct InProcessRun {
    pub steps: u64,
    pub sim_time_s: f64,
    /// Why the mission ended (`None`: stopped by the caller before it did).
    pub end_reason: Option<EndReason>,
    pub coverage_fraction: f64,
    /// First time the fleet's coverage reached 95 %, s.
    pub time_to_95_s: Option<f64>,
    pub collisions: u32,
    /// Safety breaches on the true state, over the fleet.
    pub breaches: Breaches,
    pub agents: Vec<DeputyReport>,
    pub rta: Vec<RtaStats>,
    /// Actuator commands applied in a tick other than the one they answered
    /// (only with delayed messages).
    pub stale_commands: u64,
}

/// A message held back by the hook.
enum Held {
    Sensors(Box<Sensors>),
    Actuator(ActuatorCommand),
    Fleet(DeputyId, FleetMessage),
}

type Factory<'a> = Box<dyn FnMut(DeputyId) -> Result<FlightSoftware, SetupError> + 'a>;

/// A mission flown tick by tick in this process.
pub struct Mission<'a> {
    pub sc: Scenario,
    lock: Lockstep,
    /// The flight software of every deputy whose process is running.
    pub crew: BTreeMap<DeputyId, FlightSoftware>,
    make: Factory<'a>,
    hook: Box<dyn Hook + 'a>,
    held: BTreeMap<u64, Vec<Held>>,
    fleet_every: u64,
    time_to_95_s: Option<f64>,
    end: Option<EndReason>,
    stale_commands: u64,
}

impl<'a> Mission<'a> {
    /// Deputies `1..=sc.agents.count`, each with the flight software `make`
    /// builds (called again for a deputy the hook starts anew).
    pub fn new(
        sc: &Scenario,
        make: impl FnMut(DeputyId) -> Result<FlightSoftware, SetupError> + 'a,
    ) -> Result<Self, SetupError> {
        let mut m = Self {
            fleet_every: ((sc.agents.fleet_period_s / sc.mission.dt_s).round() as u64).max(1),
            sc: sc.clone(),
            lock: Lockstep::new(sc.clone()),
            crew: BTreeMap::new(),
            make: Box::new(make),
            hook: Box::new(()),
            held: BTreeMap::new(),
            time_to_95_s: None,
            end: None,
            stale_commands: 0,
        };
        for id in (1..=sc.agents.count).map(DeputyId) {
            m.lock.arrive(id);
            let fsw = (m.make)(id)?;
            m.crew.insert(id, fsw);
        }
        // Ids are unique here, so no join can be refused.
        m.lock.admit();
        Ok(m)
    }

    /// Fly on from a world and crew of one tick boundary (a course of
    /// action's seed, [`coa`]): the world has closed the tick before and
    /// each flight software has stepped it. A deputy the hook starts anew
    /// gets fresh flight software flying `sc.agents.controller`.
    pub fn resume(
        sc: &Scenario,
        lock: Lockstep,
        crew: BTreeMap<DeputyId, FlightSoftware>,
    ) -> Mission<'static> {
        let sc2 = sc.clone();
        Mission {
            fleet_every: ((sc.agents.fleet_period_s / sc.mission.dt_s).round() as u64).max(1),
            sc: sc.clone(),
            lock,
            crew,
            make: Box::new(move |id| FlightSoftware::new(id, sc2.agents.controller, &sc2)),
            hook: Box::new(()),
            held: BTreeMap::new(),
            time_to_95_s: None,
            end: None,
            stale_commands: 0,
        }
    }

    /// Every deputy flies `sc.agents.controller`, sharing `nets` (the
    /// `nncs` controller's networks, if any).
    pub fn with_nets(sc: &'a Scenario, nets: Option<&'a PolicySet>) -> Result<Self, SetupError> {
        let kind = sc.agents.controller;
        Self::new(sc, move |id| {
            let c = Controller::with_policy(kind, sc, nets)?;
            FlightSoftware::with_controller(id, c, nets.cloned(), sc)
        })
    }

    /// Fly with `hook` overriding every message.
    pub fn with_hook(mut self, hook: impl Hook + 'a) -> Self {
        self.hook = Box::new(hook);
        self
    }

    pub fn world(&self) -> &World {
        &self.lock.world
    }

    /// Has the mission ended (time up, coverage reached when that ends it,
    /// or every deputy gone)?
    pub fn done(&self) -> bool {
        self.end.is_some()
            || self.lock.world.tick >= self.sc.max_ticks()
            || (self.sc.mission.end_on_coverage
                && self.lock.world.coverage_fraction() >= self.sc.mission.coverage_target)
    }

    /// Apply the roster changes the hook asked for.
    fn roster(&mut self) -> Result<(), SetupError> {
        let mut roster = Roster::default();
        self.hook.before_tick(self.lock.world.tick, &mut roster);
        for id in roster.remove {
            self.crew.remove(&id);
            self.lock.depart(id);
        }
        for id in roster.start {
            if let std::collections::btree_map::Entry::Vacant(e) = self.crew.entry(id) {
                e.insert((self.make)(id)?);
                self.lock.arrive(id);
            }
        }
        // Starts are admitted now, at the tick boundary, in id order.
        self.lock.admit();
        Ok(())
    }

    /// Hand a message to its receiver now or later.
    fn route<M>(&mut self, fate: Fate<M>, hold: impl FnOnce(M) -> Held) -> Option<M> {
        match fate {
            Fate::Deliver(m) | Fate::Delay { ticks: 0, msg: m } => Some(m),
            Fate::Drop => None,
            Fate::Delay { ticks, msg } => {
                let due = self.lock.world.tick.saturating_add(ticks);
                self.held.entry(due).or_default().push(hold(msg));
                None
            }
        }
    }

    /// One tick: the hook's roster changes, every live deputy senses and
    /// commands, fleet messages go out, the world steps.
    pub fn step(&mut self) -> Result<(), SetupError> {
        if self.done() {
            return Ok(());
        }
        self.roster()?;
        let live = match self.lock.begin_tick() {
            Ok(live) => live,
            Err(reason) => {
                self.end = Some(reason);
                return Ok(());
            }
        };
        let tick = self.lock.world.tick;
        let mut sensors: Vec<Sensors> = Vec::new();
        let mut commands: Vec<ActuatorCommand> = Vec::new();
        let mut radio: Vec<(DeputyId, FleetMessage)> = Vec::new();
        for h in self.held.remove(&tick).unwrap_or_default() {
            match h {
                Held::Sensors(s) => sensors.push(*s),
                Held::Actuator(c) => commands.push(c),
                Held::Fleet(to, m) => radio.push((to, m)),
            }
        }
        // Messages held back from earlier ticks arrive first.
        for (to, m) in radio.drain(..) {
            if let Some(fsw) = self.crew.get_mut(&to) {
                fsw.receive(m);
            }
        }
        for id in &live {
            if let Some(msg) = self.lock.sense(*id) {
                let fate = self.hook.sensors(tick, msg);
                if let Some(m) = self.route(fate, |m| Held::Sensors(Box::new(m))) {
                    sensors.push(m);
                }
            }
        }
        let mut outbox = Vec::new();
        for msg in sensors {
            let Some(fsw) = self.crew.get_mut(&msg.deputy) else {
                continue;
            };
            let Ok(out) = fsw.step(&msg) else { continue };
            if out.observation.tick.is_multiple_of(self.fleet_every) {
                outbox.push(fsw.fleet_message(out.observation.tick));
            }
            let fate = self.hook.actuator(tick, out.command);
            if let Some(c) = self.route(fate, Held::Actuator) {
                commands.push(c);
            }
        }
        let mut act = BTreeMap::new();
        for c in commands {
            if !live.contains(&c.deputy) {
                continue;
            }
            if c.tick != tick {
                self.stale_commands += 1;
            }
            act.insert(
                c.deputy,
                self.lock
                    .world
                    .saturate(c.deputy, c.thrust_hill_n, c.torque_body_nm),
            );
        }
        let to: Vec<DeputyId> = self.crew.keys().copied().collect();
        for m in outbox {
            for &id in to.iter().filter(|&&id| id != m.from) {
                let fate = self.hook.fleet(tick, id, m.clone());
                if let Some(m) = self.route(fate, |m| Held::Fleet(id, m)) {
                    if let Some(fsw) = self.crew.get_mut(&id) {
                        fsw.receive(m);
                    }
                }
            }
        }
        self.lock
            .close_tick(&live, |id| act.contains_key(&id), &act);
        if self.time_to_95_s.is_none() && self.lock.world.coverage_fraction() >= 0.95 {
            self.time_to_95_s = Some(self.lock.world.t_s);
        }
        Ok(())
    }

    pub fn finish(self) -> InProcessRun {
        let w = &self.lock.world;
        let end_reason = self.end.or_else(|| {
            if w.tick >= self.sc.max_ticks() {
                Some(EndReason::MaxTime)
            } else if self.sc.mission.end_on_coverage
                && w.coverage_fraction() >= self.sc.mission.coverage_target
            {
                Some(EndReason::CoverageReached)
            } else {
                None
            }
        });
        InProcessRun {
            steps: w.tick,
            sim_time_s: w.t_s,
            end_reason,
            coverage_fraction: w.coverage_fraction(),
            time_to_95_s: self.time_to_95_s,
            collisions: w.collisions,
            breaches: w.breaches,
            agents: w.deputy_reports(),
            rta: self.crew.into_values().map(|f| f.stats).collect(),
            stale_commands: self.stale_commands,
        }
    }

    /// Every thruster lost: step the world on for `ticks` with zero thrust
    /// and torque, the flight software no longer acting, calling `each`
    /// with the world after every step (truth-side breaches keep counting).
    pub fn coast(&mut self, ticks: u64, mut each: impl FnMut(&World)) {
        let none = BTreeMap::new();
        for _ in 0..ticks {
            self.lock.world.step(&none);
            each(&self.lock.world);
        }
    }

    /// Fly until the mission ends.
    pub fn run(mut self) -> Result<InProcessRun, SetupError> {
        while !self.done() {
            self.step()?;
        }
        Ok(self.finish())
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
pub fn fly_with(sc: &Scenario, nets: Option<&PolicySet>) -> Result<InProcessRun, SetupError> {
    Mission::with_nets(sc, nets)?.run()
}
