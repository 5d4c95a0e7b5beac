//! Ground ↔ deputy, on the radio: commands and what became of them.
//!
//! * ground station → deputy: [`Command`] on `deputy/<id>/command`, with a
//!   sequence number so a deputy can discard duplicates;
//! * deputy → ground station: [`CommandOutcome`] on `deputy/<id>/ack`:
//!   applied (with an answer, for queries), or refused with a typed
//!   [`Refusal`]. The station answers [`Outcome::NoAnswer`] itself when the
//!   deputy says nothing in time.
//!
//! The operator's side of a command (operator → station) is
//! [`crate::operator`].

use crate::wire::Message;
use crate::{ControllerKind, DeputyId};
use serde::{Deserialize, Serialize};
use std::fmt;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum CommandBody {
    /// Switch the primary controller.
    SetController(ControllerKind),
    /// Turn an RTA constraint on or off (hard constraints refuse to turn off).
    RtaSetEnabled { constraint: String, enabled: bool },
    /// Set an RTA constraint parameter (validated against its range).
    RtaSetParam {
        constraint: String,
        param: String,
        value: f64,
    },
    /// Reorder the soft RTA constraints, highest priority (relaxed last) first.
    RtaSetPriority { order: Vec<String> },
    /// Change nothing; answer with the RTA configuration ([`RtaReport`]).
    RtaShow,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Monotonic per ground station; a deputy ignores a seq it has already applied.
    pub seq: u64,
    pub body: CommandBody,
}

impl Message for Command {
    const KIND: u8 = 4;
    const NAME: &'static str = "Command";
}

/// What became of a command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandOutcome {
    pub deputy: DeputyId,
    pub seq: u64,
    pub outcome: Outcome,
}

impl Message for CommandOutcome {
    const KIND: u8 = 10;
    const NAME: &'static str = "CommandOutcome";
}

/// The three ways a command can end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Outcome {
    /// The deputy applied it; queries carry their answer.
    Applied(Option<Answer>),
    /// The deputy refused it, and nothing changed.
    Refused(Refusal),
    /// The deputy did not answer: the ground station's own outcome.
    NoAnswer(NoAnswer),
}

impl Outcome {
    pub fn applied(&self) -> bool {
        matches!(self, Outcome::Applied(_))
    }

    /// The deputy itself answered (applied or refused).
    pub fn answered(&self) -> bool {
        !matches!(self, Outcome::NoAnswer(_))
    }

    /// `applied`, `refused` or `no-answer`.
    pub fn status(&self) -> &'static str {
        match self {
            Outcome::Applied(_) => "applied",
            Outcome::Refused(_) => "refused",
            Outcome::NoAnswer(_) => "no-answer",
        }
    }

    /// Why it was not applied, in words.
    pub fn reason(&self) -> Option<String> {
        match self {
            Outcome::Applied(_) => None,
            Outcome::Refused(r) => Some(r.to_string()),
            Outcome::NoAnswer(n) => Some(n.to_string()),
        }
    }
}

/// The answer of an applied query.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Answer {
    /// The RTA's configuration (`RtaShow`).
    RtaConfig(RtaReport),
}

/// Why a deputy refused a command (it changed nothing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Refusal {
    /// The deputy flies without an RTA.
    RtaOff,
    /// The deputy's constraint set has no such constraint.
    UnknownConstraint {
        constraint: String,
        known: Vec<String>,
    },
    /// The constraint has no such parameter.
    UnknownParameter {
        constraint: String,
        param: String,
        known: Vec<String>,
    },
    /// The value is outside the parameter's range; the old value stays.
    OutOfRange {
        constraint: String,
        param: String,
        value: f64,
        unit: String,
        min: f64,
        max: f64,
        kept: f64,
    },
    /// Hard constraints (collisions) cannot be disabled.
    HardConstraint { constraint: String },
    /// A priority order must list every soft constraint exactly once.
    BadPriority {
        expected: Vec<String>,
        got: Vec<String>,
    },
    /// The sequence number was applied already (or an older one).
    Duplicate { seq: u64, last_applied: u64 },
    /// The controller cannot be flown (e.g. its policy is missing or does
    /// not match this build).
    ControllerUnavailable {
        controller: ControllerKind,
        reason: String,
    },
    /// The deputy's command queue was full: it did not look at the command.
    Busy,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::RtaOff => write!(f, "this deputy flies with rta.set = \"off\""),
            Refusal::UnknownConstraint { constraint, known } => write!(
                f,
                "constraint set has no constraint `{constraint}`; it has: {}",
                known.join(", ")
            ),
            Refusal::UnknownParameter {
                constraint,
                param,
                known,
            } => write!(
                f,
                "constraint `{constraint}` has no parameter `{param}`; it has: {}",
                known.join(", ")
            ),
            Refusal::OutOfRange {
                constraint,
                param,
                value,
                unit,
                min,
                max,
                kept,
            } => write!(
                f,
                "`{constraint}.{param}` = {value} {unit} rejected: must be in [{min}, {max}] {unit}; keeping {kept}"
            ),
            Refusal::HardConstraint { constraint } => write!(
                f,
                "`{constraint}` is a hard constraint (collision): it cannot be disabled"
            ),
            Refusal::BadPriority { expected, got } => write!(
                f,
                "priority order must list every soft constraint exactly once; expected {expected:?}, got {got:?}"
            ),
            Refusal::Duplicate { seq, last_applied } => write!(
                f,
                "duplicate or stale command (seq {seq} ≤ last applied {last_applied})"
            ),
            Refusal::ControllerUnavailable { controller, reason } => {
                write!(f, "cannot fly controller {controller}: {reason}")
            }
            Refusal::Busy => write!(
                f,
                "the deputy's command queue is full; it did not apply the command (send it again)"
            ),
        }
    }
}

/// Why the ground station has no answer from the deputy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum NoAnswer {
    /// Nothing came back within the operator's timeout.
    Timeout { deputy: DeputyId, waited_ms: u32 },
    /// The station could not send the command.
    NotSent { reason: String },
    /// The station stopped before the deputy answered.
    StationStopped,
}

impl fmt::Display for NoAnswer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NoAnswer::Timeout { deputy, waited_ms } => write!(
                f,
                "no answer from deputy {deputy} in {waited_ms} ms: it may be off the radio (the command may still arrive and be applied)"
            ),
            NoAnswer::NotSent { reason } => write!(f, "could not send: {reason}"),
            NoAnswer::StationStopped => {
                write!(f, "the ground station stopped before the deputy answered")
            }
        }
    }
}

/// A deputy's RTA configuration: every constraint in priority order, the
/// sampled-data guard, the fuel limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RtaReport {
    pub set: String,
    pub constraints: Vec<ConstraintReport>,
    pub sampled_data_guard: bool,
    pub fuel_limit: FuelLimitReport,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintReport {
    pub name: String,
    /// Hard constraints are never relaxed and cannot be disabled.
    pub hard: bool,
    pub enabled: bool,
    /// Rank among the soft constraints (1 = relaxed last); none for hard ones.
    pub rank: Option<u32>,
    /// What the constraint protects and how (its help card).
    pub help: String,
    pub params: Vec<ParamReport>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamReport {
    pub name: String,
    pub unit: String,
    pub value: f64,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    pub doc: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FuelLimitReport {
    pub enabled: bool,
    pub budget_mps: f64,
    /// Parked on a natural-motion trajectory for the rest of the mission.
    pub latched: bool,
}
