//! The mission journal: every input of the lockstep rules, in order, so a
//! restarted dynamics server rebuilds the very world it had (the world is
//! deterministic in its scenario and these inputs) and flies on from the
//! last tick it closed.
//!
//! Format: a header record (the scenario, as TOML: a journal of another
//! scenario is refused), then one record per input, each a little-endian
//! `u32` length and its bincode (standard) bytes. A crash mid-record
//! leaves a torn tail, which [`replay`] ignores (it keeps only whole
//! ticks).

use crate::lockstep::Lockstep;
use crate::scenario::Scenario;
use crate::world::Actuation;
use halo_proto::DeputyId;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;

/// One input of the lockstep rules.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Input {
    Arrive(DeputyId),
    Depart(DeputyId),
    Admit,
    /// Sensors were drawn for this deputy (the noise streams advance).
    Sense(DeputyId),
    /// The tick closed: who was live, who answered, the saturated commands.
    Close {
        live: Vec<DeputyId>,
        answered: Vec<DeputyId>,
        act: Vec<(DeputyId, [f64; 3], [f64; 3])>,
    },
}

#[derive(Debug, Serialize, Deserialize)]
struct Header {
    format: u32,
    scenario_toml: String,
}

const FORMAT: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("not a halo mission journal (or a torn header)")]
    NotAJournal,
    #[error("journal format {0}, this build reads {FORMAT}")]
    Format(u32),
    #[error("the journal is of another scenario: this server's differs in {0}")]
    OtherScenario(String),
    #[error("cannot write the journal: {0}")]
    Write(String),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard()
}

/// Write one framed record.
fn frame<T: Serialize>(w: &mut dyn Write, v: &T) -> Result<(), JournalError> {
    let bytes = bincode::serde::encode_to_vec(v, config())
        .map_err(|e| JournalError::Write(e.to_string()))?;
    let len = u32::try_from(bytes.len()).map_err(|e| JournalError::Write(e.to_string()))?;
    w.write_all(&len.to_le_bytes())
        .and_then(|_| w.write_all(&bytes))
        .map_err(|e| JournalError::Write(e.to_string()))
}

/// The next whole record at `at`, and where the one after starts.
fn unframe<T: for<'de> Deserialize<'de>>(bytes: &[u8], at: usize) -> Option<(T, usize)> {
    let len = u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?) as usize;
    let body = bytes.get(at + 4..at + 4 + len)?;
    let (v, used) = bincode::serde::decode_from_slice(body, config()).ok()?;
    (used == len).then_some((v, at + 4 + len))
}

/// Start a journal for `sc` on `w` (its header).
pub fn start(w: &mut dyn Write, sc: &Scenario) -> Result<(), JournalError> {
    frame(
        w,
        &Header {
            format: FORMAT,
            scenario_toml: sc.to_toml(),
        },
    )
}

/// Append one input.
pub fn append(w: &mut dyn Write, input: &Input) -> Result<(), JournalError> {
    frame(w, input)
}

/// A world rebuilt from a journal.
pub struct Replayed {
    pub lock: Lockstep,
    /// Bytes of the journal up to the end of the last closed tick: keep
    /// these, drop the rest, and append from here.
    pub valid_len: usize,
    /// Inputs replayed.
    pub inputs: u64,
}

/// Rebuild the world of scenario `sc` from `bytes`: every input up to the
/// last whole `Close` (a tick half-served when the server died is served
/// again).
pub fn replay(sc: &Scenario, bytes: &[u8]) -> Result<Replayed, JournalError> {
    let (h, mut at): (Header, usize) = unframe(bytes, 0).ok_or(JournalError::NotAJournal)?;
    if h.format != FORMAT {
        return Err(JournalError::Format(h.format));
    }
    let theirs: Scenario =
        toml::from_str(&h.scenario_toml).map_err(|_| JournalError::NotAJournal)?;
    let differ = sc.differences(&theirs);
    if let Some(first) = differ.first() {
        return Err(JournalError::OtherScenario(first.clone()));
    }
    let mut lock = Lockstep::new(sc.clone());
    // Inputs since the last Close, applied only once their tick closes.
    let mut open: Vec<Input> = Vec::new();
    let (mut valid_len, mut inputs) = (at, 0u64);
    while let Some((input, next)) = unframe::<Input>(bytes, at) {
        at = next;
        let closes = matches!(input, Input::Close { .. });
        open.push(input);
        if closes {
            for i in open.drain(..) {
                apply(&mut lock, i);
                inputs += 1;
            }
            valid_len = at;
        }
    }
    Ok(Replayed {
        lock,
        valid_len,
        inputs,
    })
}

fn apply(lock: &mut Lockstep, input: Input) {
    match input {
        Input::Arrive(id) => lock.arrive(id),
        Input::Depart(id) => {
            lock.depart(id);
        }
        Input::Admit => {
            lock.admit();
        }
        Input::Sense(id) => {
            lock.sense(id);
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
                            thrust_hill_n: Vector3::from(f),
                            torque_body_nm: Vector3::from(t),
                        },
                    )
                })
                .collect();
            lock.close_tick(&live, |id| answered.contains(&id), &act);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let r = replay(&sc, &bytes).unwrap();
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
            let r = replay(&sc, &full[..cut]).unwrap();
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
            matches!(replay(&other, &bytes), Err(JournalError::OtherScenario(d)) if d.contains("mission.seed"))
        );
        assert!(matches!(
            replay(&sc, b"junk"),
            Err(JournalError::NotAJournal)
        ));
    }
}
