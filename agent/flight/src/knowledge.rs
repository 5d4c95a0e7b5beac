//! What one deputy knows about the mission: which inspection points have
//! been seen (by its own camera, or reported by peers over the fleet
//! channel) and where its peers said they are going.
//!
//! Fleet messages are applied a fixed number of ticks after the tick they
//! were sent at (`agents.fleet_delay_ticks`). Radio timing therefore
//! cannot change what a deputy knows at a given tick, and lockstep runs
//! stay deterministic. A message that arrives after its scheduled tick is
//! applied at once and counted as late.

use halo_physics::inspection::Seen;
use halo_proto::fleet::{FleetMessage, Intent, RtaAdvert};
use halo_proto::DeputyId;
use std::collections::BTreeMap;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("inspection point index {index} out of range (the chief has {count} points)")]
pub struct PointIndexError {
    pub index: u16,
    pub count: usize,
}

#[derive(Debug, Clone)]
pub struct PeerIntent {
    pub intent: Intent,
    pub sent_tick: u64,
}

#[derive(Debug, Clone)]
pub struct Knowledge {
    me: DeputyId,
    /// Points known seen: own camera and peers' reports.
    seen: Seen,
    /// Points this deputy's own camera saw.
    own: Seen,
    delay_ticks: u64,
    pending: BTreeMap<u64, Vec<FleetMessage>>,
    peers: BTreeMap<DeputyId, PeerIntent>,
    last_heard: BTreeMap<DeputyId, u64>,
    /// Per peer: the RTA its newest message advertised (`None`: it flies without one).
    adverts: BTreeMap<DeputyId, Option<RtaAdvert>>,
    tick: u64,
    pub late_messages: u64,
    pub rejected_messages: u64,
}

impl Knowledge {
    pub fn new(me: DeputyId, points: usize, delay_ticks: u64) -> Self {
        Self {
            me,
            seen: Seen::new(points),
            own: Seen::new(points),
            delay_ticks,
            pending: BTreeMap::new(),
            peers: BTreeMap::new(),
            last_heard: BTreeMap::new(),
            adverts: BTreeMap::new(),
            tick: 0,
            late_messages: 0,
            rejected_messages: 0,
        }
    }

    pub fn me(&self) -> DeputyId {
        self.me
    }
    pub fn is_seen(&self, i: usize) -> bool {
        self.seen.is_seen(i)
    }
    pub fn coverage(&self) -> f64 {
        self.seen.fraction()
    }
    pub fn own_count(&self) -> usize {
        self.own.count()
    }
    pub fn seen_indices(&self) -> Vec<u16> {
        self.seen.indices().map(|i| i as u16).collect()
    }
    pub fn peers(&self) -> impl Iterator<Item = (&DeputyId, &PeerIntent)> {
        self.peers.iter()
    }
    /// What `peer` last said it is doing, if heard.
    pub fn peer(&self, peer: DeputyId) -> Option<&PeerIntent> {
        self.peers.get(&peer)
    }

    fn mark(&mut self, i: u16) -> Result<(), PointIndexError> {
        let idx = i as usize;
        if idx >= self.seen.len() {
            return Err(PointIndexError {
                index: i,
                count: self.seen.len(),
            });
        }
        self.seen.mark(idx);
        Ok(())
    }

    /// Points the own camera saw this tick.
    pub fn apply_own(&mut self, new_points: &[u16]) -> Result<(), PointIndexError> {
        for &i in new_points {
            self.mark(i)?;
            self.own.mark(i as usize);
        }
        Ok(())
    }

    /// A fleet message from the radio. Returns false if it was rejected.
    pub fn receive(&mut self, msg: FleetMessage) -> bool {
        let bad_intent = msg.intent.as_ref().is_some_and(|i| {
            !(i.arrival_t_s.is_finite() && i.r_target_hill_m.iter().all(|x| x.is_finite()))
        });
        if msg.from == self.me
            || bad_intent
            || msg
                .seen_points
                .iter()
                .any(|&i| i as usize >= self.seen.len())
        {
            self.rejected_messages += 1;
            return false;
        }
        let due = msg.tick.saturating_add(self.delay_ticks);
        if due <= self.tick {
            self.late_messages += 1;
            self.apply(msg);
        } else {
            self.pending.entry(due).or_default().push(msg);
        }
        true
    }

    /// Forget what `peer` said: its link is lost. It no longer cooperates
    /// (until it is heard again) and its claimed viewpoint is free.
    pub fn drop_peer(&mut self, peer: DeputyId) {
        self.last_heard.remove(&peer);
        self.peers.remove(&peer);
    }

    /// Sent tick of the newest fleet message applied from `peer`.
    pub fn last_heard(&self, peer: DeputyId) -> Option<u64> {
        self.last_heard.get(&peer).copied()
    }

    /// Does `peer` cooperate at `tick`: heard within `window` ticks, and
    /// its newest message advertised an enabled deputy barrier and a
    /// filter that can still brake (no fuel latch)? A silent peer, one
    /// flying without an RTA or without the deputy barrier, or a parked
    /// one does not: the full (non-cooperative) condition applies to it.
    pub fn cooperates(&self, peer: DeputyId, tick: u64, window: u64) -> bool {
        let fresh = self
            .last_heard(peer)
            .is_some_and(|t| tick.saturating_sub(t) <= window);
        let able = matches!(
            self.adverts.get(&peer),
            Some(Some(a)) if a.deputy_barrier && !a.fuel_latched
        );
        fresh && able
    }

    fn apply(&mut self, msg: FleetMessage) {
        let newest = self.last_heard.entry(msg.from).or_insert(msg.tick);
        let is_newest = msg.tick >= *newest;
        *newest = (*newest).max(msg.tick);
        if is_newest {
            self.adverts.insert(msg.from, msg.rta.clone());
        }
        for &i in &msg.seen_points {
            // Indices were checked in `receive`.
            let _ = self.mark(i);
        }
        match msg.intent {
            Some(intent) => {
                let newer = self
                    .peers
                    .get(&msg.from)
                    .is_none_or(|p| p.sent_tick <= msg.tick);
                if newer {
                    self.peers.insert(
                        msg.from,
                        PeerIntent {
                            intent,
                            sent_tick: msg.tick,
                        },
                    );
                }
            }
            None => {
                if self
                    .peers
                    .get(&msg.from)
                    .is_some_and(|p| p.sent_tick <= msg.tick)
                {
                    self.peers.remove(&msg.from);
                }
            }
        }
    }

    /// Move to `tick`, applying every fleet message due by then.
    pub fn advance(&mut self, tick: u64) {
        self.tick = tick;
        while let Some(entry) = self.pending.first_entry() {
            if *entry.key() > tick {
                break;
            }
            let msgs = entry.remove();
            for m in msgs {
                self.apply(m);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(from: u32, tick: u64, pts: Vec<u16>) -> FleetMessage {
        FleetMessage {
            from: DeputyId(from),
            tick,
            intent: None,
            seen_points: pts,
            rta: Some(advert("multi", true, false)),
        }
    }

    fn advert(set: &str, deputy_barrier: bool, fuel_latched: bool) -> RtaAdvert {
        RtaAdvert {
            set: set.into(),
            deputy_barrier,
            fuel_latched,
            fallback: false,
        }
    }

    #[test]
    fn only_a_fresh_peer_advertising_a_deputy_barrier_cooperates() {
        let mut k = Knowledge::new(DeputyId(1), 10, 0);
        k.advance(10);
        assert!(!k.cooperates(DeputyId(2), 10, 5), "never heard");
        k.receive(msg(2, 10, vec![]));
        let mut off = msg(3, 10, vec![]);
        off.rta = None;
        k.receive(off);
        let mut v1 = msg(4, 10, vec![]);
        v1.rta = Some(advert("inspection-1v1", false, false));
        k.receive(v1);
        let mut parked = msg(5, 10, vec![]);
        parked.rta = Some(advert("multi", true, true));
        k.receive(parked);
        assert!(k.cooperates(DeputyId(2), 12, 5));
        assert!(!k.cooperates(DeputyId(3), 12, 5), "rta off");
        assert!(!k.cooperates(DeputyId(4), 12, 5), "no deputy barrier");
        assert!(
            !k.cooperates(DeputyId(5), 12, 5),
            "fuel latched: cannot brake"
        );
        assert!(!k.cooperates(DeputyId(2), 16, 5), "silent too long");
        // An older message arriving late does not overwrite the newer advert.
        let mut old = msg(2, 8, vec![]);
        old.rta = None;
        k.receive(old);
        assert!(k.cooperates(DeputyId(2), 12, 5));
    }

    #[test]
    fn fleet_messages_apply_at_their_scheduled_tick() {
        let mut k = Knowledge::new(DeputyId(1), 10, 5);
        k.advance(3);
        assert!(k.receive(msg(2, 3, vec![4, 5])));
        k.advance(7);
        assert!(!k.is_seen(4));
        k.advance(8);
        assert!(k.is_seen(4) && k.is_seen(5));
        assert_eq!(k.coverage(), 0.2);
        assert_eq!(k.late_messages, 0);
        // A message past its due tick is applied at once and counted.
        assert!(k.receive(msg(3, 1, vec![9])));
        assert!(k.is_seen(9));
        assert_eq!(k.late_messages, 1);
    }

    #[test]
    fn bad_indices_and_own_echoes_are_rejected() {
        let mut k = Knowledge::new(DeputyId(1), 10, 0);
        assert!(!k.receive(msg(2, 0, vec![10])));
        assert!(!k.receive(msg(1, 0, vec![1])));
        assert_eq!(k.rejected_messages, 2);
        assert!(k.apply_own(&[3, 3, 99]).is_err());
        assert_eq!(k.own_count(), 1);
    }
}
