//! The lockstep rules: one copy, followed by the plant-bus server and by
//! the in-process mission alike, which is why a lockstep run over zenoh
//! equals the same mission flown in one process, bit for bit.
//!
//! * A deputy that appears is admitted **between ticks, in id order**, so
//!   initial states and event order never depend on which process
//!   connected first. One that leaves before it was admitted never flew.
//! * Before each tick the mission may end: the time is up, the coverage
//!   target is reached (inspection, when the scenario ends on coverage),
//!   every deputy's approach is over (docking), or every deputy that ever
//!   flew is gone.
//! * Each tick every live deputy is served its sensors once; the tick is
//!   closed with the commands that answered it, then the world steps. A
//!   deputy that did not answer is marked late and keeps its last command
//!   for at most `clock.hold_ticks` ticks (default 1), then flies zero
//!   thrust and torque: a hung flight computer's last command is never
//!   flown open-loop for long, whatever the clock mode.
//! * Every input can be journaled ([`crate::journal`]): a restarted server
//!   replays it and has the same world, to the bit.

use crate::journal::{self, Input, JournalError};
use crate::scenario::{Scenario, Task};
use crate::world::{Actuation, World, WorldError};
use halo_proto::sim::EndReason;
use halo_proto::DeputyId;
use std::collections::{BTreeMap, BTreeSet};

/// What became of a deputy that left.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Departure {
    /// It left before it was admitted: it never flew.
    NeverFlew,
    /// It was flying: now lost, its spacecraft drifts on.
    Lost,
    /// Already lost, or never seen.
    Unknown,
}

/// A world driven by the lockstep rules.
pub struct Lockstep {
    pub world: World,
    pending: BTreeSet<DeputyId>,
    ever_flown: bool,
    max_ticks: u64,
    hold_ticks: u64,
    /// Per deputy: its last command and the ticks it has been held for.
    last: BTreeMap<DeputyId, (Actuation, u64)>,
    /// Where every input is written, if anywhere.
    journal: Option<Box<dyn std::io::Write + Send>>,
    /// The first journal write that failed (the mission flies on unjournaled).
    pub journal_error: Option<JournalError>,
}

impl Lockstep {
    pub fn new(sc: Scenario) -> Self {
        let max_ticks = sc.max_ticks();
        let hold_ticks = sc.clock.hold_ticks;
        Self {
            world: World::new(sc),
            pending: BTreeSet::new(),
            ever_flown: false,
            max_ticks,
            hold_ticks,
            last: BTreeMap::new(),
            journal: None,
            journal_error: None,
        }
    }

    /// Journal every input from now on to `w`; a new journal gets its
    /// header (the mission's scenario `new_for`) first, an old one (after a
    /// replay) is appended to.
    pub fn journal_to(
        &mut self,
        mut w: Box<dyn std::io::Write + Send>,
        new_for: Option<&Scenario>,
    ) -> Result<(), JournalError> {
        if let Some(sc) = new_for {
            journal::start(&mut *w, sc)?;
        }
        self.journal = Some(w);
        Ok(())
    }

    fn note(&mut self, input: Input) {
        if let Some(w) = self.journal.as_mut() {
            let r = journal::append(&mut **w, &input).and_then(|_| {
                if matches!(input, Input::Close { .. }) {
                    w.flush().map_err(|e| JournalError::Write(e.to_string()))
                } else {
                    Ok(())
                }
            });
            if let Err(e) = r {
                // The mission flies on unjournaled; the server reports it.
                self.journal = None;
                self.journal_error = Some(e);
            }
        }
    }

    /// A deputy's process appeared; it is admitted at the next
    /// [`Lockstep::admit`].
    pub fn arrive(&mut self, id: DeputyId) {
        self.note(Input::Arrive(id));
        self.pending.insert(id);
    }

    /// The sensor readings for deputy `id` this tick (none if it is not flying).
    pub fn sense(&mut self, id: DeputyId) -> Option<halo_proto::sensors::Sensors> {
        self.note(Input::Sense(id));
        self.world.sensors(id)
    }

    /// A deputy's process is gone.
    pub fn depart(&mut self, id: DeputyId) -> Departure {
        self.note(Input::Depart(id));
        if self.pending.remove(&id) {
            return Departure::NeverFlew;
        }
        match self.world.deputy(id).map(|d| d.link) {
            Some(l) if l != halo_proto::sim::DeputyLink::Lost => {
                self.world.lose(id);
                Departure::Lost
            }
            _ => Departure::Unknown,
        }
    }

    /// Deputies waiting to be admitted.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Admit every waiting deputy, in id order (between ticks only).
    pub fn admit(&mut self) -> Vec<(DeputyId, Result<(), WorldError>)> {
        self.note(Input::Admit);
        self.admit_waiting()
    }

    fn admit_waiting(&mut self) -> Vec<(DeputyId, Result<(), WorldError>)> {
        let admitted: Vec<_> = std::mem::take(&mut self.pending)
            .into_iter()
            .map(|id| (id, self.world.join(id)))
            .collect();
        self.ever_flown |= !self.world.live_ids().is_empty();
        admitted
    }

    /// The live deputies to serve this tick, or why the mission ends now.
    pub fn begin_tick(&mut self) -> Result<Vec<DeputyId>, EndReason> {
        let w = &self.world;
        if w.tick >= self.max_ticks {
            return Err(EndReason::MaxTime);
        }
        let sc = w.scenario();
        match sc.mission.task {
            Task::Inspection => {
                if sc.mission.end_on_coverage && w.coverage_fraction() >= sc.mission.coverage_target
                {
                    return Err(EndReason::CoverageReached);
                }
            }
            Task::Docking => {
                if w.docking_over() {
                    return Err(EndReason::DockingOver);
                }
            }
        }
        let live = w.live_ids();
        self.ever_flown |= !live.is_empty();
        if live.is_empty() && self.ever_flown {
            return Err(EndReason::NoDeputies);
        }
        Ok(live)
    }

    /// Close the tick: record which of `live` answered (`act` holds their
    /// saturated commands for this tick), hold a missing command for at
    /// most `hold_ticks` ticks and zero it after, step the world, then
    /// admit the deputies that appeared.
    pub fn close_tick(
        &mut self,
        live: &[DeputyId],
        answered: impl Fn(DeputyId) -> bool,
        act: &BTreeMap<DeputyId, Actuation>,
    ) -> Vec<(DeputyId, Result<(), WorldError>)> {
        if self.journal.is_some() {
            let input = Input::Close {
                live: live.to_vec(),
                answered: live.iter().copied().filter(|id| answered(*id)).collect(),
                act: act
                    .iter()
                    .map(|(id, a)| (*id, a.thrust_hill_n.into(), a.torque_body_nm.into()))
                    .collect(),
            };
            self.note(input);
        }
        let mut flown = BTreeMap::new();
        for &id in live {
            let ok = answered(id);
            self.world.mark(id, ok);
            match act.get(&id).filter(|_| ok) {
                Some(a) => {
                    self.last.insert(id, (*a, 0));
                    flown.insert(id, *a);
                }
                None => match self.last.get_mut(&id) {
                    Some((a, age)) if *age < self.hold_ticks => {
                        *age += 1;
                        flown.insert(id, *a);
                        self.world.count_missing(id, true);
                    }
                    _ => {
                        self.last.remove(&id);
                        self.world.count_missing(id, false);
                    }
                },
            }
        }
        // A lost deputy's spacecraft drifts: nothing is held for it.
        self.last.retain(|id, _| live.contains(id));
        self.world.step(&flown);
        self.admit_waiting()
    }
}

/// A world rebuilt from a journal ([`Lockstep::replay`]).
pub struct Replayed {
    pub lock: Lockstep,
    /// Bytes of the journal up to the end of the last closed tick: keep
    /// these, drop the rest, and append from here.
    pub valid_len: usize,
    /// Inputs replayed.
    pub inputs: u64,
}

impl Lockstep {
    /// Rebuild the world of scenario `sc` from a journal's `bytes`: every
    /// input up to the last whole tick.
    pub fn replay(sc: &Scenario, bytes: &[u8]) -> Result<Replayed, JournalError> {
        Self::replay_to(sc, bytes, u64::MAX)
    }

    /// As [`Lockstep::replay`], stopping when the world reaches tick
    /// `tick` (its start, before any sensing for it): the world of that
    /// moment, or of the last tick journalled if that is earlier.
    pub fn replay_to(sc: &Scenario, bytes: &[u8], tick: u64) -> Result<Replayed, JournalError> {
        Self::replay_with(sc, bytes, tick, |_| {})
    }

    /// As [`Lockstep::replay_to`], calling `each` with the world after every
    /// tick it closes (the flown truth, tick by tick: `halo ground coa check`).
    pub fn replay_with(
        sc: &Scenario,
        bytes: &[u8],
        tick: u64,
        mut each: impl FnMut(&World),
    ) -> Result<Replayed, JournalError> {
        let (inputs, valid_len) = journal::read(sc, bytes)?;
        let mut lock = Lockstep::new(sc.clone());
        let mut n = 0u64;
        for i in inputs {
            if lock.world.tick >= tick {
                break;
            }
            let closes = matches!(i, Input::Close { .. });
            lock.apply(i);
            n += 1;
            if closes {
                each(&lock.world);
            }
        }
        Ok(Replayed {
            lock,
            valid_len,
            inputs: n,
        })
    }

    fn apply(&mut self, input: Input) {
        match input {
            Input::Arrive(id) => self.arrive(id),
            Input::Depart(id) => {
                self.depart(id);
            }
            Input::Admit => {
                self.admit();
            }
            Input::Sense(id) => {
                self.sense(id);
            }
            Input::Close {
                live,
                answered,
                act,
            } => {
                let act: BTreeMap<DeputyId, Actuation> = act
                    .into_iter()
                    .map(|(id, f, t)| {
                        (
                            id,
                            Actuation {
                                thrust_hill_n: f.into(),
                                torque_body_nm: t.into(),
                            },
                        )
                    })
                    .collect();
                self.close_tick(&live, |id| answered.contains(&id), &act);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(agents: u32) -> Scenario {
        let mut sc = Scenario::default();
        sc.agents.count = agents;
        sc.mission.max_time_s = 5.0;
        sc
    }

    #[test]
    fn joins_wait_for_the_tick_boundary_and_come_in_id_order() {
        let mut a = Lockstep::new(scenario(2));
        a.arrive(DeputyId(2));
        a.arrive(DeputyId(1));
        assert!(a.world.live_ids().is_empty(), "not before admit");
        let order: Vec<DeputyId> = a.admit().into_iter().map(|(id, _)| id).collect();
        assert_eq!(order, [DeputyId(1), DeputyId(2)]);
        let mut b = Lockstep::new(scenario(2));
        b.arrive(DeputyId(1));
        b.arrive(DeputyId(2));
        b.admit();
        for id in [DeputyId(1), DeputyId(2)] {
            assert_eq!(
                a.world.deputy(id).map(|d| d.initial_state),
                b.world.deputy(id).map(|d| d.initial_state)
            );
        }
    }

    #[test]
    fn the_mission_ends_on_time_on_coverage_and_when_everyone_left() {
        let mut l = Lockstep::new(scenario(1));
        l.arrive(DeputyId(1));
        assert_eq!(l.depart(DeputyId(1)), Departure::NeverFlew);
        // Nobody ever flew: the server keeps waiting (no end yet).
        assert_eq!(l.begin_tick(), Ok(vec![]));
        l.arrive(DeputyId(1));
        l.admit();
        let mut ticks = 0;
        let end = loop {
            match l.begin_tick() {
                Ok(live) => {
                    l.close_tick(&live, |_| true, &BTreeMap::new());
                    ticks += 1;
                }
                Err(e) => break e,
            }
        };
        assert_eq!((end, ticks), (EndReason::MaxTime, 5));
        let mut l = Lockstep::new(scenario(1));
        l.arrive(DeputyId(1));
        l.admit();
        assert_eq!(l.depart(DeputyId(1)), Departure::Lost);
        assert_eq!(l.depart(DeputyId(1)), Departure::Unknown);
        assert_eq!(l.begin_tick(), Err(EndReason::NoDeputies));
        let mut sc = scenario(1);
        sc.mission.coverage_target = 1e-9;
        sc.inspection.camera = halo_physics::inspection::CameraPointing::ChiefPointing;
        let mut l = Lockstep::new(sc);
        l.arrive(DeputyId(1));
        l.admit();
        let live = l.begin_tick().unwrap();
        l.close_tick(&live, |_| true, &BTreeMap::new());
        assert_eq!(l.begin_tick(), Err(EndReason::CoverageReached));
    }

    #[test]
    fn a_missing_command_is_held_for_hold_ticks_then_zeroed() {
        for hold in [0u64, 1, 3] {
            let mut sc = scenario(1);
            sc.mission.max_time_s = 20.0;
            sc.clock.hold_ticks = hold;
            let mut l = Lockstep::new(sc);
            l.arrive(DeputyId(1));
            l.admit();
            let push = Actuation {
                thrust_hill_n: nalgebra::Vector3::new(1.0, 0.0, 0.0),
                ..Default::default()
            };
            let one: BTreeMap<_, _> = [(DeputyId(1), push)].into();
            // One answered tick, then silence (a hung flight computer).
            let live = l.begin_tick().unwrap();
            l.close_tick(&live, |_| true, &one);
            let dv0 = l.world.deputy(DeputyId(1)).unwrap().delta_v_mps;
            for _ in 0..10 {
                let live = l.begin_tick().unwrap();
                l.close_tick(&live, |_| false, &BTreeMap::new());
            }
            let d = l.world.deputy(DeputyId(1)).unwrap();
            // 1 N on 12 kg for 1 s: 1/12 m/s per tick flown.
            let per_tick = 1.0 / 12.0;
            assert!(
                (d.delta_v_mps - dv0 - hold as f64 * per_tick).abs() < 1e-12,
                "hold {hold}: Δv {} after the answer",
                d.delta_v_mps - dv0
            );
            assert_eq!((d.held_ticks, d.zeroed_ticks), (hold, 10 - hold));
            assert_eq!(d.late_ticks, 10);
            assert_eq!((d.longest_late_run, d.longest_held_run), (10, hold));
            // An answer ends the stretch; a second, shorter one is held
            // again from its start and the longest runs stay.
            let live = l.begin_tick().unwrap();
            l.close_tick(&live, |_| true, &one);
            for _ in 0..4 {
                let live = l.begin_tick().unwrap();
                l.close_tick(&live, |_| false, &BTreeMap::new());
            }
            let d = l.world.deputy(DeputyId(1)).unwrap();
            assert_eq!(d.held_ticks, 2 * hold, "hold {hold}");
            assert_eq!((d.longest_late_run, d.longest_held_run), (10, hold));
        }
    }

    #[test]
    fn a_silent_deputy_is_marked_late_and_flies_zero_thrust() {
        let mut l = Lockstep::new(scenario(1));
        l.arrive(DeputyId(1));
        l.admit();
        let live = l.begin_tick().unwrap();
        l.close_tick(&live, |_| false, &BTreeMap::new());
        let d = l.world.deputy(DeputyId(1)).unwrap();
        assert_eq!((d.late_ticks, d.commands_received), (1, 0));
        assert_eq!(d.delta_v_mps, 0.0);
    }
}

#[cfg(test)]
mod journal_tests {
    use super::*;
    use crate::journal::JournalError;
    use std::io::Write;

    /// A small mission driven by the lockstep rules, journaled to memory.
    fn fly(sc: &Scenario, ticks: u64) -> (Lockstep, Vec<u8>) {
        let mut l = Lockstep::new(sc.clone());
        let buf = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        l.journal_to(Box::new(Shared(buf.clone())), Some(sc))
            .unwrap();
        l.arrive(DeputyId(2));
        l.arrive(DeputyId(1));
        l.admit();
        for k in 0..ticks {
            let live = l.begin_tick().unwrap();
            for id in &live {
                l.sense(*id);
            }
            let act: BTreeMap<DeputyId, Actuation> = live
                .iter()
                .map(|id| {
                    let u = 0.01 * ((k as f64) * 0.1 + id.0 as f64).sin();
                    (
                        *id,
                        l.world.saturate(*id, [u, -u, 0.5 * u], [0.0, 1e-4, 0.0]),
                    )
                })
                .collect();
            // Deputy 2 misses every fifth tick.
            l.close_tick(&live, |id| id.0 == 1 || k % 5 != 0, &act);
        }
        let bytes = buf.lock().unwrap().clone();
        (l, bytes)
    }

    struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn scenario() -> Scenario {
        let mut sc = Scenario::default();
        sc.agents.count = 2;
        sc.sensors.position_sigma_m = 0.5;
        sc.sensors.velocity_sigma_mps = 0.01;
        sc
    }

    #[test]
    fn a_replayed_journal_is_the_same_world_to_the_bit() {
        let sc = scenario();
        let (flown, bytes) = fly(&sc, 40);
        let r = Lockstep::replay(&sc, &bytes).unwrap();
        assert_eq!(r.valid_len, bytes.len());
        assert_eq!(r.lock.world.tick, flown.world.tick);
        assert_eq!(r.lock.world.deputy_reports(), flown.world.deputy_reports());
        assert!(flown.world.deputy_reports()[0].delta_v_mps > 0.0);
        // The noise streams were replayed too: the next readings agree.
        let (mut a, mut b) = (r.lock, flown);
        for id in [DeputyId(1), DeputyId(2)] {
            assert_eq!(a.sense(id), b.sense(id));
        }
    }

    #[test]
    fn a_torn_tail_is_dropped_back_to_the_last_closed_tick() {
        let sc = scenario();
        let (_, full) = fly(&sc, 10);
        let (at9, nine) = fly(&sc, 9);
        // Cut inside the tenth tick: the world is the ninth tick's.
        for cut in [nine.len() + 3, full.len() - 1] {
            let r = Lockstep::replay(&sc, &full[..cut]).unwrap();
            assert_eq!(r.valid_len, nine.len(), "cut at {cut}");
            assert_eq!(r.lock.world.tick, at9.world.tick);
        }
    }

    #[test]
    fn a_journal_of_another_scenario_or_no_journal_is_refused() {
        let sc = scenario();
        let (_, bytes) = fly(&sc, 2);
        let mut other = sc.clone();
        other.mission.seed = 9;
        assert!(
            matches!(Lockstep::replay(&other, &bytes), Err(JournalError::OtherScenario(d)) if d.contains("mission.seed"))
        );
        assert!(matches!(
            Lockstep::replay(&sc, b"junk"),
            Err(JournalError::NotAJournal)
        ));
    }
}
