//! Ground commands on board: each applied once, whatever number of times it
//! arrives (the station's resends, the operator's retries through a
//! restarted station), each repeat answered with its first outcome, and a
//! log of what was applied for `agent-<id>.json`.

use halo_flight::software::FlightSoftware;
use halo_proto::command::{
    Answer, Answered, Command, CommandBody, Outcome, Refusal, Seen, Snapshot,
};
use halo_proto::telemetry::Telemetry;
use halo_proto::DeputyId;
use serde::{Deserialize, Serialize};

/// Outcomes remembered for repeats: far more than a station has in flight.
const REMEMBERED: usize = 256;

/// One command the deputy acted on (`agent-<id>.json` → `commands`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandEntry {
    pub seq: u64,
    pub request: u64,
    /// Mission time it was acted on, s (none before the first tick).
    pub t_s: Option<f64>,
    /// `applied` or `refused`.
    pub status: String,
    /// Times it came again and was answered with this outcome, unapplied.
    pub repeats: u32,
}

/// The deputy's side of the command link.
#[derive(Debug)]
pub struct OnBoard {
    answered: Answered,
    pub log: Vec<CommandEntry>,
    /// Commands refused as older than the last applied (never seen).
    pub stale: u64,
}

impl Default for OnBoard {
    fn default() -> Self {
        Self {
            answered: Answered::new(REMEMBERED),
            log: Vec::new(),
            stale: 0,
        }
    }
}

impl OnBoard {
    /// Replace the outcome remembered for `c` (an override's answer once
    /// its first tick has flown): repeats are answered with it.
    pub fn complete(&mut self, c: &Command, outcome: &Outcome) {
        self.answered.replace(c, outcome);
    }

    /// Act on `c` at mission time `t_s`: apply it (or answer a query) if it
    /// is new, else answer with what was answered the first time.
    pub fn handle(
        &mut self,
        id: DeputyId,
        c: &Command,
        t_s: Option<f64>,
        fsw: &mut FlightSoftware,
        latest: Option<&Telemetry>,
    ) -> Outcome {
        match self.answered.check(c) {
            Seen::Again(first) => {
                tracing::debug!(deputy = %id, seq = c.seq, request = c.request, "command came again: answered with its first outcome");
                if let Some(e) = self
                    .log
                    .iter_mut()
                    .rev()
                    .find(|e| e.request == c.request || e.seq == c.seq)
                {
                    e.repeats += 1;
                }
                first
            }
            Seen::Stale { last_applied } => {
                self.stale += 1;
                tracing::debug!(deputy = %id, seq = c.seq, "stale command refused");
                Outcome::Refused(Refusal::Duplicate {
                    seq: c.seq,
                    last_applied,
                })
            }
            Seen::New => {
                let outcome = match &c.body {
                    CommandBody::Snapshot => {
                        Outcome::Applied(Some(Answer::Snapshot(Box::new(Snapshot {
                            telemetry: latest.cloned(),
                            rta: fsw.rta().map(halo_flight::safety::report),
                            last_applied_seq: self.answered.last_seq(),
                            commands_answered: self.answered.answered(),
                        }))))
                    }
                    body => match fsw.apply(body) {
                        Ok(answer) => {
                            if !body.is_query() {
                                tracing::info!(deputy = %id, seq = c.seq, command = ?body, "ground command applied");
                            }
                            Outcome::Applied(answer)
                        }
                        Err(refusal) => {
                            tracing::warn!(deputy = %id, seq = c.seq, command = ?body, reason = %refusal, "ground command refused");
                            Outcome::Refused(refusal)
                        }
                    },
                };
                self.answered.record(c, &outcome);
                if !c.body.is_query() {
                    self.log.push(CommandEntry {
                        seq: c.seq,
                        request: c.request,
                        t_s,
                        status: outcome.status().to_string(),
                        repeats: 0,
                    });
                }
                outcome
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_proto::ControllerKind;
    use halo_world::scenario::Scenario;

    #[test]
    fn a_resent_command_changes_the_flight_software_once_and_is_logged_once() {
        let sc = Scenario::default();
        let id = DeputyId(1);
        let mut fsw = FlightSoftware::new(id, ControllerKind::Baseline, &sc).unwrap();
        let mut ob = OnBoard::default();
        let order = |f: &FlightSoftware| {
            halo_flight::safety::report(f.rta().unwrap())
                .constraints
                .iter()
                .map(|c| c.enabled)
                .collect::<Vec<_>>()
        };
        let soft = halo_flight::safety::report(fsw.rta().unwrap())
            .constraints
            .iter()
            .find(|c| !c.hard)
            .map(|c| c.name.clone())
            .unwrap();
        let off = Command {
            seq: 100,
            request: 1,
            body: CommandBody::RtaSetEnabled {
                constraint: soft.clone(),
                enabled: false,
            },
        };
        assert_eq!(
            ob.handle(id, &off, Some(1.0), &mut fsw, None),
            Outcome::Applied(None)
        );
        let after_first = order(&fsw);
        // The operator turns it back on; then the first command arrives again
        // (a station's resend): it must not turn the constraint off again.
        let on = Command {
            seq: 101,
            request: 2,
            body: CommandBody::RtaSetEnabled {
                constraint: soft,
                enabled: true,
            },
        };
        ob.handle(id, &on, Some(2.0), &mut fsw, None);
        let back_on = order(&fsw);
        assert_ne!(after_first, back_on);
        let again = ob.handle(id, &off, Some(3.0), &mut fsw, None);
        assert_eq!(again, Outcome::Applied(None));
        assert_eq!(order(&fsw), back_on, "a repeat was applied again");
        // Through a restarted station: a new sequence number, the same request.
        let retried = Command { seq: 500, ..off };
        ob.handle(id, &retried, Some(4.0), &mut fsw, None);
        assert_eq!(order(&fsw), back_on);
        assert_eq!(ob.log.len(), 2);
        assert_eq!(ob.log[0].repeats, 2);
        // A snapshot is answered afresh and is not a logged command.
        let snap = Command {
            seq: 501,
            request: 3,
            body: CommandBody::Snapshot,
        };
        let Outcome::Applied(Some(Answer::Snapshot(s))) =
            ob.handle(id, &snap, None, &mut fsw, None)
        else {
            panic!("a snapshot answers with the deputy's state");
        };
        assert_eq!((s.last_applied_seq, s.commands_answered), (Some(101), 2));
        assert_eq!(ob.log.len(), 2);
        // An override's outcome completed after its first tick is what a
        // repeat gets, and it is not counted twice.
        let hold = Command {
            seq: 502,
            request: 4,
            body: CommandBody::Override(halo_proto::OverrideCommand::Hold),
        };
        let mut world = halo_world::world::World::new(sc.clone());
        world.join(id).unwrap();
        fsw.step(&world.sensors(id).expect("deputy 1 flies"))
            .unwrap();
        assert_eq!(
            ob.handle(id, &hold, Some(1.0), &mut fsw, None),
            Outcome::Applied(None)
        );
        let flown = Outcome::Applied(Some(Answer::OverrideFlown(fsw.override_flown(1, 1.0))));
        ob.complete(&hold, &flown);
        assert_eq!(ob.handle(id, &hold, Some(2.0), &mut fsw, None), flown);
        assert_eq!(ob.log.len(), 3);
        assert_eq!(ob.log[2].repeats, 1);
    }
}
