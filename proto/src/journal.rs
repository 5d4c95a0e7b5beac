//! A deputy's flight-software journal: every input its flight software
//! took, in order, since it started. The flight software is transport-free
//! and deterministic, so a fresh one fed the same inputs reaches the same
//! state bit for bit: the journal *is* its state, serialised. The ground
//! asks for it ([`crate::command::CommandBody::Journal`]) to seed courses
//! of action (`halo ground coa`) from exactly what each deputy knows.

use crate::body::CommandBody;
use crate::fleet::FleetMessage;
use crate::sensors::Sensors;
use crate::{ControllerKind, DeputyId};
use serde::{Deserialize, Serialize};

/// One input of the flight software.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FswInput {
    /// A control tick on these sensor readings.
    Step(Box<Sensors>),
    /// A fleet message heard on a crosslink.
    Fleet(FleetMessage),
    /// A ground command applied (or refused: it changed nothing then).
    Apply(CommandBody),
    /// The ground link was lost too long: park.
    Park,
    /// The ground link came back: leave that parking.
    Unpark,
    /// A crosslink was lost: forget what that peer said.
    DropPeer(DeputyId),
}

/// A deputy's journal: how its flight software was built, then its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FswJournal {
    pub deputy: DeputyId,
    /// The controller it started with (`halo agent --controller`).
    pub controller: ControllerKind,
    pub inputs: Vec<FswInput>,
}

impl FswJournal {
    /// The last tick stepped, if any.
    pub fn last_tick(&self) -> Option<u64> {
        self.inputs.iter().rev().find_map(|i| match i {
            FswInput::Step(s) => Some(s.tick),
            _ => None,
        })
    }

    /// Index of the first step at tick `tick` or later (`inputs.len()`
    /// when none is journalled yet).
    pub fn step_index(&self, tick: u64) -> usize {
        self.inputs
            .iter()
            .position(|i| matches!(i, FswInput::Step(s) if s.tick >= tick))
            .unwrap_or(self.inputs.len())
    }

    /// The inputs that made the state the flight software stepped tick
    /// `tick` from: everything before that step, then every fleet message
    /// of an earlier tick heard after it (a crosslink's message can arrive
    /// after the tick it was sent for was stepped; the in-process mission
    /// hands it over at once). `skip`: the index of one input to leave out
    /// (the course of action under test, applied by the caller instead).
    pub fn cut(&self, tick: u64, skip: Option<usize>) -> Vec<FswInput> {
        let at = self.step_index(tick);
        let mut out: Vec<FswInput> = self.inputs[..at]
            .iter()
            .enumerate()
            .filter(|(i, _)| Some(*i) != skip)
            .map(|(_, x)| x.clone())
            .collect();
        out.extend(
            self.inputs[at..]
                .iter()
                .filter(|x| matches!(x, FswInput::Fleet(m) if m.tick < tick))
                .cloned(),
        );
        out
    }

    /// Index of the last `Apply(body)` journalled, and the tick stepped
    /// first after it (none yet: `None`).
    pub fn last_applied(&self, body: &CommandBody) -> Option<(usize, Option<u64>)> {
        let i = self
            .inputs
            .iter()
            .rposition(|x| matches!(x, FswInput::Apply(b) if b == body))?;
        let next = self.inputs[i..].iter().find_map(|x| match x {
            FswInput::Step(s) => Some(s.tick),
            _ => None,
        });
        Some((i, next))
    }
}
