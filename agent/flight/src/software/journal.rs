//! The flight software's journal: every input it takes, kept so that a
//! fresh flight software fed them reaches the very same state
//! ([`FlightSoftware::replay`]; `halo ground coa` seeds from it).

use super::{FlightSoftware, SetupError};
use halo_proto::fleet::FleetMessage;
use halo_proto::journal::{FswInput, FswJournal};
use halo_proto::{ControllerKind, DeputyId};
use halo_world::scenario::Scenario;

/// Most inputs a journal holds (≈ 0.4 kB each, so that it fits in one
/// answer, `halo_proto::wire::MAX_LARGE_BODY_BYTES`: some 8 orbits at the
/// default rates); then it stops.
pub const JOURNAL_MAX_INPUTS: usize = 100_000;

impl FlightSoftware {
    /// Journal every input from now on (a deputy process does, from its
    /// start): [`FlightSoftware::journal`] then serialises its state.
    pub fn keep_journal(&mut self) {
        self.journal.get_or_insert_with(Vec::new);
    }

    /// The journal kept so far (none unless [`FlightSoftware::keep_journal`]).
    pub fn journal(&self) -> Option<FswJournal> {
        self.journal.as_ref().map(|inputs| FswJournal {
            deputy: self.id,
            controller: self.started_with,
            inputs: inputs.clone(),
        })
    }

    pub(super) fn journal_input(&mut self, input: impl FnOnce() -> FswInput) {
        if let Some(j) = self.journal.as_mut() {
            if j.len() >= JOURNAL_MAX_INPUTS {
                tracing::warn!(deputy = %self.id, inputs = j.len(), "flight-software journal full: no more courses of action for this deputy until it restarts");
                self.journal = None;
                self.journal_full = true;
                return;
            }
            j.push(input());
        }
    }

    /// Flight software rebuilt from journalled `inputs`: a fresh one for
    /// deputy `id` flying `controller`, fed them in order. The flight
    /// software is deterministic, so it is in the very state the one that
    /// took them was in (bit for bit).
    pub fn replay(
        id: DeputyId,
        controller: ControllerKind,
        sc: &Scenario,
        inputs: &[FswInput],
    ) -> Result<Self, SetupError> {
        let mut fsw = Self::new(id, controller, sc)?;
        for input in inputs {
            fsw.take(input);
        }
        Ok(fsw)
    }

    /// Take one journalled input (its outcome, as when it was first taken,
    /// is not needed again).
    pub fn take(&mut self, input: &FswInput) {
        match input {
            FswInput::Step(s) => {
                let _ = self.step(s);
            }
            FswInput::Fleet(m) => {
                self.receive(m.clone());
            }
            FswInput::Apply(body) => {
                let _ = self.apply(body);
            }
            FswInput::Park => {
                self.park();
            }
            FswInput::Unpark => {
                self.unpark();
            }
            FswInput::DropPeer(p) => self.drop_peer(*p),
        }
    }

    /// A fleet message heard on a crosslink (`false`: rejected, see
    /// [`Knowledge::receive`]).
    pub fn receive(&mut self, msg: FleetMessage) -> bool {
        self.journal_input(|| FswInput::Fleet(msg.clone()));
        self.knowledge.receive(msg)
    }

    /// A crosslink was lost: forget what `peer` said.
    pub fn drop_peer(&mut self, peer: DeputyId) {
        self.journal_input(|| FswInput::DropPeer(peer));
        self.knowledge.drop_peer(peer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_proto::command::{Answer, CommandBody, Refusal};

    #[test]
    fn a_journal_replays_to_the_same_state_and_a_full_one_is_refused_with_its_reason() {
        let sc = Scenario::default();
        let mut fsw = FlightSoftware::new(DeputyId(1), ControllerKind::Baseline, &sc).unwrap();
        assert!(matches!(
            fsw.apply(&CommandBody::Journal),
            Err(Refusal::Unsupported { .. })
        ));
        fsw.keep_journal();
        let peer = FlightSoftware::new(DeputyId(2), ControllerKind::Baseline, &sc).unwrap();
        fsw.receive(peer.fleet_message(0));
        fsw.apply(&CommandBody::SetController(ControllerKind::Nmt))
            .unwrap();
        let Ok(Some(Answer::Journal(j))) = fsw.apply(&CommandBody::Journal) else {
            panic!("a journal")
        };
        // The query itself is not an input.
        assert_eq!(j.inputs.len(), 2);
        let again = FlightSoftware::replay(j.deputy, j.controller, &sc, &j.inputs).unwrap();
        assert_eq!(again.controller.kind, ControllerKind::Nmt);
        assert_eq!(
            again.knowledge.last_heard(DeputyId(2)),
            fsw.knowledge.last_heard(DeputyId(2))
        );
        for _ in 0..JOURNAL_MAX_INPUTS {
            fsw.journal_input(|| FswInput::Unpark);
        }
        assert!(fsw.journal().is_none());
        let Err(Refusal::Unsupported { reason }) = fsw.apply(&CommandBody::Journal) else {
            panic!("refused")
        };
        assert!(reason.contains("filled up"), "{reason}");
    }
}
