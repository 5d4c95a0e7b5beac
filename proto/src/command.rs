//! Ground ↔ deputy, on the radio: commands and what became of them.
//!
//! * ground station → deputy: [`Command`] on `deputy/<id>/command`, with the
//!   station's sequence number and the operator's request id;
//! * deputy → ground station: [`CommandOutcome`] on `deputy/<id>/ack`:
//!   applied (with an answer, for queries), or refused with a typed
//!   [`Refusal`]. The station answers [`Outcome::NoAnswer`] itself when the
//!   deputy says nothing in time.
//!
//! The operator's side of a command (operator → station) is
//! [`crate::operator`].
//!
//! A command may arrive more than once: the station sends it again while no
//! outcome has come back (an acknowledgement lost on the radio), and the
//! operator asks again through a restarted station. [`Answered`] is the
//! deputy's memory of what it answered: a command it has seen (same
//! request, or same sequence number) is answered with its first outcome and
//! never applied twice.

pub use crate::body::CommandBody;
use crate::telemetry::Telemetry;
use crate::wire::Message;
pub use crate::OverrideCommand;
use crate::{ControllerKind, DeputyId};
use serde::{Deserialize, Serialize};
use std::fmt;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Monotonic across station restarts (it starts at the wall clock):
    /// a deputy refuses one older than the last it applied.
    pub seq: u64,
    /// The operator's id for this command, the same on every resend and
    /// through every station: a deputy applies each request once.
    pub request: u64,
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
    // It may carry a flight-software journal (`Answer::Journal`).
    const LARGE: bool = true;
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
    /// The deputy's state (`Snapshot`).
    Snapshot(Box<Snapshot>),
    /// An override, answered once the deputy has flown its first tick:
    /// what the RTA did to it then.
    OverrideFlown(OverrideFlown),
    /// The flight software's journal (`Journal`).
    Journal(Box<crate::journal::FswJournal>),
}

/// How the RTA treated an override's first tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OverrideFlown {
    pub tick: u64,
    /// Mission time of that tick, s.
    pub t_s: f64,
    /// Whether the RTA changed the override's command (false with no RTA).
    pub modified: bool,
    /// ‖u_act − u_des‖, N.
    pub correction_n: f64,
    /// The constraints binding then, with their barrier value h.
    pub binding: Vec<crate::telemetry::BindingConstraint>,
    /// The backup that flew instead, if one did.
    pub fallback: Option<String>,
}

impl fmt::Display for OverrideFlown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.modified {
            return write!(f, "flown unmodified by the RTA at t = {:.1} s", self.t_s);
        }
        let binding: Vec<String> = self
            .binding
            .iter()
            .map(|b| format!("{} (h {:.3})", b.name, b.h))
            .collect();
        write!(
            f,
            "the RTA modified it at t = {:.1} s: |Δu| {:.4} N, binding {}",
            self.t_s,
            self.correction_n,
            if binding.is_empty() {
                "-".to_string()
            } else {
                binding.join(", ")
            }
        )?;
        if let Some(b) = &self.fallback {
            write!(f, ", backup {b} flew")?;
        }
        Ok(())
    }
}

/// A deputy's state, as a station needs it to pick up a fleet: its latest
/// telemetry (none before its first tick), its RTA configuration (none with
/// `rta.set = "off"`), and the last command it applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub telemetry: Option<Telemetry>,
    pub rta: Option<RtaReport>,
    pub last_applied_seq: Option<u64>,
    /// Commands applied or refused so far (queries not counted).
    pub commands_answered: u64,
}

/// What [`Answered::check`] says about a command that has just arrived.
#[derive(Debug, Clone, PartialEq)]
pub enum Seen {
    /// Not seen before: apply it (then [`Answered::record`] the outcome).
    New,
    /// Seen before: answer this, its first outcome, and apply nothing.
    Again(Outcome),
    /// Older than the last one applied and no longer remembered: refuse.
    Stale { last_applied: u64 },
}

/// A deputy's memory of the commands it answered: the last `capacity`
/// outcomes by request and sequence number, and the last sequence number
/// applied. Queries are not remembered (they are answered afresh).
#[derive(Debug, Clone)]
pub struct Answered {
    recent: std::collections::VecDeque<(u64, u64, Outcome)>,
    capacity: usize,
    last_seq: Option<u64>,
    answered: u64,
}

impl Answered {
    pub fn new(capacity: usize) -> Self {
        Self {
            recent: std::collections::VecDeque::new(),
            capacity: capacity.max(1),
            last_seq: None,
            answered: 0,
        }
    }

    pub fn check(&self, c: &Command) -> Seen {
        if c.body.is_query() {
            return Seen::New;
        }
        if let Some((_, _, o)) = self
            .recent
            .iter()
            .find(|(req, seq, _)| *req == c.request || *seq == c.seq)
        {
            return Seen::Again(o.clone());
        }
        match self.last_seq {
            Some(last) if c.seq <= last => Seen::Stale { last_applied: last },
            _ => Seen::New,
        }
    }

    /// Remember the outcome of a command [`Seen::New`] (queries are not).
    pub fn record(&mut self, c: &Command, o: &Outcome) {
        if c.body.is_query() {
            return;
        }
        self.answered += 1;
        self.last_seq = Some(self.last_seq.map_or(c.seq, |l| l.max(c.seq)));
        if self.recent.len() == self.capacity {
            self.recent.pop_front();
        }
        self.recent.push_back((c.request, c.seq, o.clone()));
    }

    /// Replace the outcome remembered for `c` (recorded before), without
    /// counting it again.
    pub fn replace(&mut self, c: &Command, o: &Outcome) {
        if let Some(e) = self
            .recent
            .iter_mut()
            .find(|(r, s, _)| *r == c.request && *s == c.seq)
        {
            e.2 = o.clone();
        }
    }

    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    /// Commands applied or refused (not queries, not repeats).
    pub fn answered(&self) -> u64 {
        self.answered
    }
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
    /// This part of the deputy does not answer such a command.
    Unsupported { reason: String },
    /// The policy set cannot be flown (missing, or not a flight policy of
    /// this build); the deputy keeps flying what it flew.
    PolicyUnavailable { name: String, reason: String },
    /// The override is out of range, or cannot be flown now.
    BadOverride { reason: String },
    /// `release` with no override in force.
    NothingToRelease,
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
            Refusal::Unsupported { reason } => write!(f, "not supported: {reason}"),
            Refusal::PolicyUnavailable { name, reason } => write!(
                f,
                "cannot fly policy `{name}`: {reason} (`halo ground policy list` lists the installed ones); still flying the previous one"
            ),
            Refusal::BadOverride { reason } => write!(f, "override refused: {reason}"),
            Refusal::NothingToRelease => write!(f, "no override in force: nothing to release"),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u64, request: u64) -> Command {
        Command {
            seq,
            request,
            body: CommandBody::RtaSetEnabled {
                constraint: "keep_out".into(),
                enabled: true,
            },
        }
    }

    #[test]
    fn a_command_sent_again_is_answered_with_its_first_outcome_and_not_applied_twice() {
        let mut a = Answered::new(4);
        let first = cmd(10, 7);
        assert_eq!(a.check(&first), Seen::New);
        let refused = Outcome::Refused(Refusal::RtaOff);
        a.record(&first, &refused);
        // The station's resend (same seq) and the operator's retry through a
        // restarted station (same request, a new and larger seq).
        assert_eq!(a.check(&first), Seen::Again(refused.clone()));
        assert_eq!(a.check(&cmd(99, 7)), Seen::Again(refused));
        // An older one, never seen: refused as stale; a newer one is new.
        assert_eq!(a.check(&cmd(5, 1)), Seen::Stale { last_applied: 10 });
        assert_eq!(a.check(&cmd(11, 2)), Seen::New);
        assert_eq!((a.last_seq(), a.answered()), (Some(10), 1));
    }

    #[test]
    fn a_command_reads_back_from_its_own_words() {
        for body in [
            CommandBody::RtaShow,
            CommandBody::RtaSetEnabled {
                constraint: "sun_keep_out".into(),
                enabled: false,
            },
            CommandBody::RtaSetParam {
                constraint: "speed_limit".into(),
                param: "v0_mps".into(),
                value: -0.25,
            },
            CommandBody::RtaSetPriority {
                order: vec!["a".into(), "b".into()],
            },
            CommandBody::SetController(ControllerKind::Nmt),
            CommandBody::SetPolicy {
                name: "fuel-saver".into(),
            },
            CommandBody::Override(OverrideCommand::Abort),
            CommandBody::Override(OverrideCommand::Goto {
                r_hill_m: [0.0, 120.5, -30.0],
            }),
            CommandBody::Override(OverrideCommand::Burn {
                dv_hill_mps: [0.05, 0.0, 1e-3],
            }),
            CommandBody::Release,
            CommandBody::Snapshot,
        ] {
            assert_eq!(
                body.to_string().parse::<CommandBody>(),
                Ok(body.clone()),
                "{body}"
            );
        }
        assert_eq!(
            "policy set baseline".parse(),
            Ok(CommandBody::SetController(ControllerKind::Baseline))
        );
        for bad in [
            "",
            "rta",
            "rta set a b",
            "rta set a b NaN",
            "override goto 1 2",
            "override fly",
            "controller warp",
        ] {
            assert!(bad.parse::<CommandBody>().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn queries_are_answered_afresh_and_the_memory_is_bounded() {
        let mut a = Answered::new(2);
        for (seq, req) in [(1, 1), (2, 2), (3, 3)] {
            let c = cmd(seq, req);
            a.record(&c, &Outcome::Applied(None));
        }
        // Request 1 has been forgotten: its seq is stale, not applied again.
        assert_eq!(a.check(&cmd(1, 1)), Seen::Stale { last_applied: 3 });
        assert!(matches!(a.check(&cmd(3, 3)), Seen::Again(_)));
        let q = Command {
            seq: 2,
            request: 50,
            body: CommandBody::Snapshot,
        };
        assert_eq!(a.check(&q), Seen::New);
        a.record(&q, &Outcome::Applied(None));
        assert_eq!(a.check(&q), Seen::New);
        assert_eq!(a.answered(), 3);
    }
}
