//! Courses of action: what each option would do, flown ahead in this
//! process from the fleet's state of one tick.
//!
//! **Seed.** The world of tick *T* is rebuilt from the dynamics server's
//! journal ([`Lockstep::replay_to`]); each deputy's flight software from
//! its own journal ([`FswJournal::cut`], [`FlightSoftware::replay`]). Both
//! are deterministic in their inputs, so the seed is the fleet of tick *T*
//! bit for bit. The sensor noise to come is not known to a prediction:
//! the seeded world draws from fresh streams ([`World::reseed_noise`]);
//! with noise off that changes nothing.
//!
//! **Forward.** The option's command is applied to the subject deputy's
//! flight software as the deputy applies a ground command, and the
//! in-process mission flies everyone, the rest of the fleet on what they
//! fly, for the horizon. Flown in lockstep with noise off, the prediction
//! of the option then selected is what the fleet flies, to the bit
//! (`tests/e2e/coa.rs`).

use crate::{Mission, SetupError};
use halo_flight::FlightSoftware;
use halo_proto::command::{CommandBody, OverrideCommand};
use halo_proto::journal::FswJournal;
use halo_proto::{ControllerKind, DeputyId};
use halo_world::journal::JournalError;
use halo_world::lockstep::Lockstep;
use halo_world::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One option the operator can choose for a deputy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Course {
    /// Its name in the table (`policy balanced`, `controller baseline`, `park`, …).
    pub name: String,
    /// The ground command that selects it.
    pub command: CommandBody,
}

impl Course {
    pub fn new(command: CommandBody) -> Self {
        Self {
            name: command.to_string(),
            command,
        }
    }
}

/// The standard options, in a fixed order (their numbers are `coa
/// select`'s): each policy set in `policies`, the classical controllers,
/// park, abort, then `extra` (a manual plan, say).
pub fn courses(policies: &[String], extra: impl IntoIterator<Item = Course>) -> Vec<Course> {
    let mut v: Vec<Course> = policies
        .iter()
        .map(|p| Course::new(CommandBody::SetPolicy { name: p.clone() }))
        .collect();
    for k in [
        ControllerKind::Baseline,
        ControllerKind::Nmt,
        ControllerKind::None,
    ] {
        v.push(Course::new(CommandBody::SetController(k)));
    }
    v.push(Course::new(CommandBody::Override(OverrideCommand::Park)));
    v.push(Course::new(CommandBody::Override(OverrideCommand::Abort)));
    v.extend(extra);
    v
}

/// Why no prediction could be made.
#[derive(Debug, thiserror::Error)]
pub enum CoaError {
    #[error("the world journal: {0}")]
    World(#[from] JournalError),
    #[error("the world journal reaches tick {reached}, not tick {asked}")]
    WorldShort { asked: u64, reached: u64 },
    #[error("deputy {0} flies in the world but gave no journal")]
    NoJournal(DeputyId),
    #[error("deputy {0} is not flying at tick {1}")]
    NotFlying(DeputyId, u64),
    #[error("deputy {deputy}'s journal reaches tick {reached:?}, not tick {asked}")]
    JournalShort {
        deputy: DeputyId,
        asked: u64,
        reached: Option<u64>,
    },
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error("a prediction's worker thread stopped")]
    Worker,
}

/// The fleet of one tick, ready to be flown ahead.
pub struct Seed<'a> {
    pub sc: &'a Scenario,
    pub world_journal: &'a [u8],
    pub journals: &'a [FswJournal],
    /// The tick the prediction starts at (the fleet has stepped the one before).
    pub tick: u64,
    /// One input of one deputy's journal to leave out: the course being
    /// checked, applied by the prediction instead.
    pub skip: Option<(DeputyId, usize)>,
}

/// One predicted tick of the subject deputy (truth of the prediction's world).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub tick: u64,
    pub t_s: f64,
    pub r_hill_m: [f64; 3],
    pub v_hill_mps: [f64; 3],
    /// Δv spent since the prediction's start, m/s.
    pub dv_mps: f64,
}

/// What one course is predicted to do over the horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    pub course: Course,
    /// The deputy refused the command (then nothing else is predicted).
    pub refused: Option<String>,
    pub delta_v_mps: f64,
    /// From the start, s; none when the fleet does not reach
    /// `mission.coverage_target` within the horizon.
    pub time_to_target_s: Option<f64>,
    pub coverage_end: f64,
    /// Inspection points the subject itself first sees over the horizon.
    pub points_own: u32,
    pub min_chief_m: f64,
    /// To the nearest other deputy (none alone).
    pub min_peer_m: Option<f64>,
    pub rta_interventions: u64,
    /// Hard breaches on the prediction's truth, over the fleet.
    pub hard_breaches: u64,
    /// The subject's state after every tick flown.
    pub points: Vec<Point>,
}

/// Predictions of every course, from one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Forecast {
    pub deputy: DeputyId,
    pub tick: u64,
    pub t_s: f64,
    pub horizon_s: f64,
    pub predictions: Vec<Prediction>,
}

impl Seed<'_> {
    /// The world and crew of tick `self.tick`, fresh (each prediction flies its own).
    pub fn mission(&self) -> Result<Mission<'static>, CoaError> {
        let replayed = Lockstep::replay_to(self.sc, self.world_journal, self.tick)?;
        let mut lock = replayed.lock;
        if lock.world.tick != self.tick {
            return Err(CoaError::WorldShort {
                asked: self.tick,
                reached: lock.world.tick,
            });
        }
        lock.world.reseed_noise(0xC0A ^ self.tick);
        let mut crew = BTreeMap::new();
        let flying: Vec<DeputyId> = lock.world.live_ids();
        for id in flying {
            let j = self
                .journals
                .iter()
                .find(|j| j.deputy == id)
                .ok_or(CoaError::NoJournal(id))?;
            if j.last_tick().is_none_or(|t| t + 1 < self.tick) {
                return Err(CoaError::JournalShort {
                    deputy: id,
                    asked: self.tick,
                    reached: j.last_tick(),
                });
            }
            let skip = self.skip.filter(|(d, _)| *d == id).map(|(_, i)| i);
            let fsw = FlightSoftware::replay(id, j.controller, self.sc, &j.cut(self.tick, skip))?;
            crew.insert(id, fsw);
        }
        Ok(Mission::resume(self.sc, lock, crew))
    }

    /// Fly `course` for deputy `id` for `horizon_s` (or to the mission's end).
    pub fn predict(
        &self,
        id: DeputyId,
        course: &Course,
        horizon_s: f64,
    ) -> Result<Prediction, CoaError> {
        let mut m = self.mission()?;
        let sc = self.sc;
        let start = m
            .world()
            .deputy(id)
            .ok_or(CoaError::NotFlying(id, self.tick))?;
        let (dv0, t0) = (start.delta_v_mps, m.world().t_s);
        let min_chief0 = start.x_hill.fixed_rows::<3>(0).norm();
        let points0 = start.points_inspected;
        let breaches0 = m.world().breaches.hard();
        let coverage0 = m.world().coverage_fraction();
        let fsw = m
            .crew
            .get_mut(&id)
            .ok_or(CoaError::NotFlying(id, self.tick))?;
        let interventions0 = fsw.stats.interventions;
        let mut p = Prediction {
            course: course.clone(),
            refused: None,
            delta_v_mps: 0.0,
            time_to_target_s: None,
            coverage_end: coverage0,
            points_own: 0,
            min_chief_m: min_chief0,
            min_peer_m: None,
            rta_interventions: 0,
            hard_breaches: 0,
            points: Vec::new(),
        };
        if let Err(r) = fsw.apply(&course.command) {
            p.refused = Some(r.to_string());
            return Ok(p);
        }
        let ticks = (horizon_s / sc.mission.dt_s).round() as u64;
        let mut target = (coverage0 >= sc.mission.coverage_target).then_some(0.0);
        for _ in 0..ticks {
            if m.done() {
                break;
            }
            m.step()?;
            let w = m.world();
            let Some(d) = w.deputy(id) else { break };
            let r = d.x_hill.fixed_rows::<3>(0).into_owned();
            p.min_chief_m = p.min_chief_m.min(r.norm());
            for o in w.deputies().filter(|o| o.id != id) {
                let gap = (o.x_hill.fixed_rows::<3>(0) - r).norm();
                p.min_peer_m = Some(p.min_peer_m.map_or(gap, |m: f64| m.min(gap)));
            }
            if target.is_none() && w.coverage_fraction() >= sc.mission.coverage_target {
                target = Some(w.t_s - t0);
            }
            let x = &d.x_hill;
            p.points.push(Point {
                tick: w.tick,
                t_s: w.t_s,
                r_hill_m: [x[0], x[1], x[2]],
                v_hill_mps: [x[3], x[4], x[5]],
                dv_mps: d.delta_v_mps - dv0,
            });
        }
        let w = m.world();
        p.time_to_target_s = target;
        p.coverage_end = w.coverage_fraction();
        p.delta_v_mps = w.deputy(id).map_or(0.0, |d| d.delta_v_mps - dv0);
        p.points_own = w.deputy(id).map_or(0, |d| d.points_inspected - points0);
        p.hard_breaches = w.breaches.hard() - breaches0;
        p.rta_interventions = m
            .crew
            .get(&id)
            .map_or(0, |f| f.stats.interventions - interventions0);
        Ok(p)
    }

    /// Every course for deputy `id`, flown on every core; `each` is
    /// called as each one is done (a progress bar).
    pub fn forecast(
        &self,
        id: DeputyId,
        courses: &[Course],
        horizon_s: f64,
        mut each: impl FnMut(&Prediction),
    ) -> Result<Forecast, CoaError> {
        let workers = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(courses.len().max(1));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let (tx, rx) = std::sync::mpsc::channel();
        let mut slots: Vec<Option<Result<Prediction, CoaError>>> =
            courses.iter().map(|_| None).collect();
        std::thread::scope(|scope| {
            for _ in 0..workers {
                let (tx, next) = (tx.clone(), &next);
                scope.spawn(move || loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(c) = courses.get(i) else { break };
                    if tx.send((i, self.predict(id, c, horizon_s))).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            for (i, r) in rx {
                if let Ok(p) = &r {
                    each(p);
                }
                slots[i] = Some(r);
            }
        });
        let predictions = slots
            .into_iter()
            .map(|r| r.unwrap_or(Err(CoaError::Worker)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Forecast {
            deputy: id,
            tick: self.tick,
            t_s: self.tick as f64 * self.sc.mission.dt_s,
            horizon_s,
            predictions,
        })
    }
}

/// A selected course and its prediction, saved by `halo ground coa
/// select` to be checked against the flight (`coa check`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    pub deputy: DeputyId,
    /// Its number in the table (1-based).
    pub number: usize,
    /// The tick the deputy first flew it (the prediction starts there).
    pub tick: u64,
    pub horizon_s: f64,
    pub prediction: Prediction,
}

/// A prediction against the flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    pub deputy: DeputyId,
    /// Predicted points the world journal has flown so far, of all.
    pub compared: usize,
    pub predicted: usize,
    /// Every compared state equal to the bit.
    pub exact: bool,
    pub max_position_error_m: f64,
    pub median_position_error_m: f64,
    pub max_velocity_error_mps: f64,
    pub final_position_error_m: f64,
    /// Δv over the compared ticks: predicted, flown.
    pub delta_v_predicted_mps: f64,
    pub delta_v_flown_mps: f64,
}

/// Compare `sel` with the truth the world journal records.
pub fn check(sc: &Scenario, world_journal: &[u8], sel: &Selection) -> Result<Check, CoaError> {
    let id = sel.deputy;
    let pts = &sel.prediction.points;
    let last = pts.last().map_or(sel.tick, |p| p.tick);
    let mut flown: BTreeMap<u64, ([f64; 6], f64)> = BTreeMap::new();
    let mut dv_start = None;
    Lockstep::replay_with(sc, world_journal, last, |w| {
        if let Some(d) = w.deputy(id) {
            let x = &d.x_hill;
            if w.tick == sel.tick {
                dv_start = Some(d.delta_v_mps);
            }
            if w.tick > sel.tick {
                flown.insert(
                    w.tick,
                    ([x[0], x[1], x[2], x[3], x[4], x[5]], d.delta_v_mps),
                );
            }
        }
    })?;
    let mut errs = Vec::new();
    let (mut exact, mut max_v, mut dv_pred, mut dv_flown) = (true, 0.0f64, 0.0, 0.0);
    for p in pts {
        let Some((x, dv)) = flown.get(&p.tick) else {
            break;
        };
        let dr = (0..3)
            .map(|i| (p.r_hill_m[i] - x[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let dvel = (0..3)
            .map(|i| (p.v_hill_mps[i] - x[3 + i]).powi(2))
            .sum::<f64>()
            .sqrt();
        exact &= p.r_hill_m == [x[0], x[1], x[2]] && p.v_hill_mps == [x[3], x[4], x[5]];
        errs.push(dr);
        max_v = max_v.max(dvel);
        dv_pred = p.dv_mps;
        dv_flown = dv - dv_start.unwrap_or(*dv);
    }
    let compared = errs.len();
    let final_err = errs.last().copied().unwrap_or(0.0);
    let max_err = errs.iter().copied().fold(0.0, f64::max);
    let mut sorted = errs.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    Ok(Check {
        deputy: id,
        compared,
        predicted: pts.len(),
        exact: exact && compared > 0,
        max_position_error_m: max_err,
        median_position_error_m: median,
        max_velocity_error_mps: max_v,
        final_position_error_m: final_err,
        delta_v_predicted_mps: dv_pred,
        delta_v_flown_mps: dv_flown,
    })
}

/// What to optimise when ranking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Prefer {
    /// Least Δv first.
    Fuel,
    /// Soonest to the coverage target first (then least Δv).
    Time,
}

/// Indices of `f.predictions`, best first: refused courses and those with
/// a predicted hard breach last, then by the preference.
pub fn rank(f: &Forecast, prefer: Prefer) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..f.predictions.len()).collect();
    let key = |p: &Prediction| {
        let bad = p.refused.is_some() || p.hard_breaches > 0;
        let time = p.time_to_target_s.unwrap_or(f64::INFINITY);
        match prefer {
            Prefer::Fuel => (bad, p.delta_v_mps, time),
            Prefer::Time => (bad, time, p.delta_v_mps),
        }
    };
    idx.sort_by(|&a, &b| {
        let (ka, kb) = (key(&f.predictions[a]), key(&f.predictions[b]));
        ka.0.cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(ka.2.total_cmp(&kb.2))
            .then(a.cmp(&b))
    });
    idx
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::sync::{Arc, Mutex};

    /// A journal file in memory.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);
    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0
                .lock()
                .map_err(|_| std::io::ErrorKind::Other)?
                .extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn scenario(noisy: bool) -> Scenario {
        let mut sc = Scenario::default();
        sc.agents.count = 3;
        sc.agents.controller = ControllerKind::Baseline;
        if noisy {
            sc.sensors.position_sigma_m = 0.5;
            sc.sensors.velocity_sigma_mps = 0.002;
            sc.sensors.neighbor_position_sigma_m = 0.5;
        }
        sc
    }

    /// A fleet flown `before` ticks with every journal kept, then `course`
    /// applied to deputy 1 as the ground applies it, then `after` ticks:
    /// (world journal, the fleet's journals at the end, deputy 1's flown states).
    fn flown(
        sc: &Scenario,
        before: u64,
        course: &Course,
        after: u64,
    ) -> (Vec<u8>, Vec<FswJournal>, Vec<Point>) {
        let buf = Shared::default();
        let mut lock = Lockstep::new(sc.clone());
        lock.journal_to(Box::new(buf.clone()), Some(sc)).unwrap();
        let mut crew = BTreeMap::new();
        for id in (1..=sc.agents.count).map(DeputyId) {
            let mut fsw = FlightSoftware::new(id, sc.agents.controller, sc).unwrap();
            fsw.keep_journal();
            lock.arrive(id);
            crew.insert(id, fsw);
        }
        lock.admit();
        let mut m = Mission::resume(sc, lock, crew);
        for _ in 0..before {
            m.step().unwrap();
        }
        m.crew
            .get_mut(&DeputyId(1))
            .unwrap()
            .apply(&course.command)
            .unwrap();
        let mut points = Vec::new();
        let dv0 = m.world().deputy(DeputyId(1)).unwrap().delta_v_mps;
        for _ in 0..after {
            m.step().unwrap();
            let w = m.world();
            let d = w.deputy(DeputyId(1)).unwrap();
            let x = d.x_hill;
            points.push(Point {
                tick: w.tick,
                t_s: w.t_s,
                r_hill_m: [x[0], x[1], x[2]],
                v_hill_mps: [x[3], x[4], x[5]],
                dv_mps: d.delta_v_mps - dv0,
            });
        }
        let journals = m.crew.values().map(|f| f.journal().unwrap()).collect();
        let bytes = buf.0.lock().unwrap().clone();
        (bytes, journals, points)
    }

    #[test]
    fn a_course_predicted_from_the_journals_is_what_the_fleet_then_flies_to_the_bit() {
        let sc = scenario(false);
        for command in [
            CommandBody::Override(OverrideCommand::Abort),
            CommandBody::Override(OverrideCommand::Park),
            CommandBody::SetController(ControllerKind::Nmt),
        ] {
            let course = Course::new(command);
            let (world, journals, flown) = flown(&sc, 60, &course, 80);
            let j1 = journals.iter().find(|j| j.deputy == DeputyId(1)).unwrap();
            let (at, next) = j1.last_applied(&course.command).unwrap();
            assert_eq!(next, Some(60), "applied between ticks 59 and 60");
            let seed = Seed {
                sc: &sc,
                world_journal: &world,
                journals: &journals,
                tick: 60,
                skip: Some((DeputyId(1), at)),
            };
            let p = seed.predict(DeputyId(1), &course, 80.0).unwrap();
            assert_eq!(p.refused, None);
            assert_eq!(p.points.len(), 80);
            assert_eq!(
                p.points, flown,
                "{}: the prediction is the flight, bit for bit",
                course.name
            );
            if course.command == CommandBody::Override(OverrideCommand::Abort) {
                assert!(p.delta_v_mps > 0.0, "abort flies out");
            }
            // The same, read from the world journal's truth as `coa check` does.
            let sel = Selection {
                deputy: DeputyId(1),
                number: 1,
                tick: 60,
                horizon_s: 80.0,
                prediction: p.clone(),
            };
            let c = check(&sc, &world, &sel).unwrap();
            assert!(
                c.exact && c.compared == 80 && c.max_position_error_m == 0.0,
                "{c:?}"
            );
            assert_eq!(c.delta_v_flown_mps, c.delta_v_predicted_mps);
            assert_eq!(c.delta_v_predicted_mps, p.delta_v_mps);
            // Another course from the same seed is another flight.
            let other = Course::new(CommandBody::Override(OverrideCommand::Hold));
            let q = seed.predict(DeputyId(1), &other, 80.0).unwrap();
            assert_ne!(q.points, flown);
        }
    }

    #[test]
    fn with_sensor_noise_the_prediction_draws_its_own_and_errs_by_a_little() {
        let sc = scenario(true);
        let course = Course::new(CommandBody::SetController(ControllerKind::Nmt));
        let (world, journals, flown) = flown(&sc, 40, &course, 60);
        let (at, _) = journals[0].last_applied(&course.command).unwrap();
        let seed = Seed {
            sc: &sc,
            world_journal: &world,
            journals: &journals,
            tick: 40,
            skip: Some((DeputyId(1), at)),
        };
        let p = seed.predict(DeputyId(1), &course, 60.0).unwrap();
        let err = p
            .points
            .iter()
            .zip(&flown)
            .map(|(a, b)| {
                (0..3)
                    .map(|i| (a.r_hill_m[i] - b.r_hill_m[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max);
        assert!(err > 0.0, "fresh noise streams: not the flight's noise");
        let sel = Selection {
            deputy: DeputyId(1),
            number: 1,
            tick: 40,
            horizon_s: 60.0,
            prediction: p,
        };
        let c = check(&sc, &world, &sel).unwrap();
        assert!(
            !c.exact && c.compared == 60 && c.max_position_error_m == err,
            "{c:?}"
        );
        assert!(err < 5.0, "half-metre noise over a minute: {err} m");
    }

    #[test]
    fn a_forecast_has_a_row_per_course_and_ranks_refused_ones_last() {
        let sc = scenario(false);
        let course = Course::new(CommandBody::Override(OverrideCommand::Hold));
        let (world, journals, _) = flown(&sc, 30, &course, 5);
        let seed = Seed {
            sc: &sc,
            world_journal: &world,
            journals: &journals,
            tick: 35,
            skip: None,
        };
        let cs = courses(&["no-such-policy".to_string()], []);
        let f = seed.forecast(DeputyId(2), &cs, 60.0, |_| {}).unwrap();
        assert_eq!(f.predictions.len(), cs.len());
        assert!(
            f.predictions[0]
                .refused
                .as_deref()
                .is_some_and(|r| r.contains("no-such-policy")),
            "{:?}",
            f.predictions[0].refused
        );
        let order = rank(&f, Prefer::Fuel);
        assert_eq!(*order.last().unwrap(), 0, "the refused course last");
        let dv: Vec<f64> = order[..order.len() - 1]
            .iter()
            .map(|&i| f.predictions[i].delta_v_mps)
            .collect();
        assert!(dv.windows(2).all(|w| w[0] <= w[1]), "{dv:?}");
        // A tick the world journal has not reached is an error, not a guess.
        let late = Seed {
            tick: 10_000,
            ..seed
        };
        assert!(matches!(late.mission(), Err(CoaError::WorldShort { .. })));
    }
}
