//! The mission journal: every input of the lockstep rules, in order, so a
//! restarted dynamics server rebuilds the very world it had (the world is
//! deterministic in its scenario and these inputs) and flies on from the
//! last tick it closed.
//!
//! Format: a header record (the scenario, as TOML: a journal of another
//! scenario is refused), then one record per input, each a little-endian
//! `u32` length and its bincode (standard) bytes. A crash mid-record
//! leaves a torn tail, which [`read`] ignores (it keeps only whole
//! ticks); [`crate::lockstep::Lockstep::replay`] rebuilds the world.

use crate::scenario::Scenario;
use halo_proto::DeputyId;
use serde::{Deserialize, Serialize};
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

/// The inputs of a journal of scenario `sc`, up to its last whole tick
/// (`Close`), and the bytes they take: a tick half-served when the server
/// died is dropped, to be served again.
pub fn read(sc: &Scenario, bytes: &[u8]) -> Result<(Vec<Input>, usize), JournalError> {
    let (h, mut at): (Header, usize) = unframe(bytes, 0).ok_or(JournalError::NotAJournal)?;
    if h.format != FORMAT {
        return Err(JournalError::Format(h.format));
    }
    let theirs: Scenario =
        toml::from_str(&h.scenario_toml).map_err(|_| JournalError::NotAJournal)?;
    if let Some(first) = sc.differences(&theirs).first() {
        return Err(JournalError::OtherScenario(first.clone()));
    }
    let (mut inputs, mut whole, mut valid_len) = (Vec::new(), 0, at);
    while let Some((input, next)) = unframe::<Input>(bytes, at) {
        at = next;
        let closes = matches!(input, Input::Close { .. });
        inputs.push(input);
        if closes {
            whole = inputs.len();
            valid_len = at;
        }
    }
    inputs.truncate(whole);
    Ok((inputs, valid_len))
}
