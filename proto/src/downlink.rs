//! Deputy → ground records with store-and-forward: telemetry and RTA
//! decision records are numbered, kept on board until the ground station
//! acknowledges them, and sent again after a loss, so the ground's record
//! has no gap; what a full on-board buffer had to drop is counted and
//! reported with the next record, never lost silently.
//!
//! ```text
//!  deputy: Outbox ──Downlink{boot, seq, record}──►  ground: RecordLog
//!          ▲                                                │
//!          └──── Heartbeat.acks: highest seq received ◄─────┘
//!                 with none missing below it
//! ```
//!
//! `boot` tells one run of a deputy process from the next (a restarted
//! deputy numbers from 0 again).

use crate::health::Ack;
use crate::keys::DeputyId;
use crate::telemetry::{RtaEvent, Telemetry};
use crate::wire::Message;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, VecDeque};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Record {
    Telemetry(Telemetry),
    Rta(RtaEvent),
}

/// One numbered record on its way to the ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Downlink {
    pub deputy: DeputyId,
    pub boot: u64,
    pub seq: u64,
    /// Records this deputy process dropped so far (its buffer was full):
    /// reported, not lost silently.
    pub dropped: u64,
    /// The lowest number the deputy still holds: it will never send one
    /// below it again, so the ground settles any gap below it as dropped.
    pub oldest: u64,
    pub record: Record,
}

impl Message for Downlink {
    const KIND: u8 = 12;
    const NAME: &'static str = "Downlink";
}

/// A record waiting on board for its acknowledgement.
#[derive(Debug, Clone)]
pub struct Pending<T> {
    pub seq: u64,
    pub item: T,
    /// When it was last sent (the sender's clock, s), if ever.
    pub sent_at_s: Option<f64>,
}

/// The deputy's bounded on-board buffer.
#[derive(Debug, Clone)]
pub struct Outbox<T> {
    capacity: usize,
    entries: VecDeque<Pending<T>>,
    next_seq: u64,
    /// Records dropped because the buffer was full (the oldest first).
    pub dropped: u64,
    /// Records sent again after no acknowledgement came.
    pub resent: u64,
}

impl<T: Clone> Outbox<T> {
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            entries: VecDeque::new(),
            next_seq: 0,
            dropped: 0,
            resent: 0,
        }
    }

    /// The number the next record gets.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The lowest number still held (the next one's if none is).
    pub fn oldest(&self) -> u64 {
        self.entries.front().map_or(self.next_seq, |p| p.seq)
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Keep a record (it gets number `next_seq()`); a full buffer drops
    /// its oldest record, counted.
    pub fn push(&mut self, item: T) -> u64 {
        if self.entries.len() >= self.capacity {
            self.entries.pop_front();
            self.dropped += 1;
        }
        let seq = self.next_seq;
        self.next_seq += 1;
        self.entries.push_back(Pending {
            seq,
            item,
            sent_at_s: None,
        });
        seq
    }

    /// Forget every record the ground has: numbered ≤ `through`.
    pub fn ack(&mut self, through: u64) {
        while self.entries.front().is_some_and(|p| p.seq <= through) {
            self.entries.pop_front();
        }
    }

    /// The records never sent yet, in order, at most `max` (they are the
    /// newest: a suffix of the buffer, found without scanning the rest).
    /// Marks them sent at `now_s`.
    pub fn fresh(&mut self, now_s: f64, max: usize) -> Vec<(u64, T)> {
        let unsent = self
            .entries
            .iter()
            .rev()
            .take_while(|p| p.sent_at_s.is_none())
            .count();
        let start = self.entries.len() - unsent;
        self.entries
            .range_mut(start..)
            .take(max)
            .map(|p| {
                p.sent_at_s = Some(now_s);
                (p.seq, p.item.clone())
            })
            .collect()
    }

    /// Records to send now, in order, at most `max`: never sent, or sent
    /// more than `resend_after_s` ago without an acknowledgement. Marks
    /// them sent at `now_s`.
    pub fn due(&mut self, now_s: f64, resend_after_s: f64, max: usize) -> Vec<(u64, T)> {
        let mut out = Vec::new();
        for p in self.entries.iter_mut() {
            if out.len() >= max {
                break;
            }
            let due = match p.sent_at_s {
                None => true,
                Some(t) => now_s - t >= resend_after_s,
            };
            if due {
                if p.sent_at_s.is_some() {
                    self.resent += 1;
                }
                p.sent_at_s = Some(now_s);
                out.push((p.seq, p.item.clone()));
            }
        }
        out
    }
}

/// What the ground has of one deputy's records.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecordLog {
    pub boot: Option<u64>,
    /// The first number not yet received (all below it have arrived).
    next: u64,
    /// Numbers received above `next` (a gap below them).
    ahead: BTreeSet<u64>,
    pub received: u64,
    pub duplicates: u64,
    /// Earlier runs of the deputy process (their records were complete or
    /// their gaps counted in `missing_before_restart`).
    pub restarts: u64,
    pub missing_before_restart: u64,
    /// What the deputy said it dropped on board (its latest count).
    pub dropped_on_board: u64,
    /// Gaps settled because the deputy no longer holds those records:
    /// dropped on board (`abandoned`, never more than `dropped_on_board`),
    /// or acknowledged before by an earlier run of this station (`earlier`:
    /// a restarted station starts with no record).
    pub abandoned: u64,
    pub earlier: u64,
}

/// How a record was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accepted {
    New,
    Duplicate,
}

impl RecordLog {
    /// Take record `seq` of run `boot`, whose sender still holds every
    /// record from `oldest` on and has dropped `dropped`.
    pub fn accept(&mut self, boot: u64, seq: u64, oldest: u64, dropped: u64) -> Accepted {
        match self.boot {
            Some(b) if b == boot => {}
            Some(_) => {
                self.missing_before_restart += self.missing_count();
                self.restarts += 1;
                // Counts carry over; the numbering starts again.
                self.next = 0;
                self.ahead.clear();
                self.dropped_on_board = 0;
                self.boot = Some(boot);
            }
            None => self.boot = Some(boot),
        }
        self.dropped_on_board = self.dropped_on_board.max(dropped);
        // Below `oldest` nothing more will come: what is missing there was dropped.
        while self.next < oldest.min(seq) {
            if !self.ahead.remove(&self.next) {
                if self.abandoned < self.dropped_on_board {
                    self.abandoned += 1;
                } else {
                    self.earlier += 1;
                }
            }
            self.next += 1;
        }
        if seq < self.next || !self.ahead.insert(seq) {
            self.duplicates += 1;
            return Accepted::Duplicate;
        }
        self.received += 1;
        while self.ahead.remove(&self.next) {
            self.next += 1;
        }
        Accepted::New
    }

    /// The acknowledgement to send: all numbered ≤ this have arrived.
    pub fn ack(&self, deputy: DeputyId) -> Option<Ack> {
        let boot = self.boot?;
        let through = self.next.checked_sub(1)?;
        Some(Ack {
            deputy,
            boot,
            through,
        })
    }

    /// Gaps below the highest number received: `[first, last]` ranges.
    pub fn missing(&self) -> Vec<(u64, u64)> {
        let mut out = Vec::new();
        let mut at = self.next;
        for &s in &self.ahead {
            if s > at {
                out.push((at, s - 1));
            }
            at = s + 1;
        }
        out
    }

    pub fn missing_count(&self) -> u64 {
        self.missing().iter().map(|(a, b)| b - a + 1).sum()
    }

    /// Highest number received in this run, if any.
    pub fn highest(&self) -> Option<u64> {
        self.ahead.last().copied().or(self.next.checked_sub(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_outbox_resends_what_is_not_acknowledged_and_counts_what_it_drops() {
        let mut o = Outbox::new(3);
        for k in 0..3u8 {
            assert_eq!(o.push(vec![k]), k as u64);
        }
        assert_eq!(o.due(0.0, 1.0, 10).len(), 3);
        assert!(o.due(0.5, 1.0, 10).is_empty(), "not yet due again");
        o.ack(0);
        let again = o.due(1.0, 1.0, 10);
        assert_eq!(again.iter().map(|(s, _)| *s).collect::<Vec<_>>(), [1, 2]);
        assert_eq!(o.resent, 2);
        // Full: the oldest goes, counted.
        o.push(vec![3]);
        o.push(vec![4]);
        assert_eq!((o.len(), o.dropped), (3, 1));
        assert_eq!(o.due(5.0, 1.0, 1).len(), 1, "at most max per call");
        // Fresh: only what was never sent, oldest first, at most max.
        let mut o = Outbox::new(8);
        o.push(vec![0]);
        assert_eq!(o.fresh(0.0, 8).len(), 1);
        for k in 1..4u8 {
            o.push(vec![k]);
        }
        let f = o.fresh(0.1, 2);
        assert_eq!(f.iter().map(|(s, _)| *s).collect::<Vec<_>>(), [1, 2]);
        assert_eq!(
            o.fresh(0.2, 8).iter().map(|(s, _)| *s).collect::<Vec<_>>(),
            [3]
        );
        assert!(o.fresh(0.3, 8).is_empty());
        assert_eq!(o.resent, 0, "a first send is not a resend");
    }

    #[test]
    fn the_log_acknowledges_the_contiguous_prefix_and_names_its_gaps() {
        let mut l = RecordLog::default();
        assert_eq!(l.ack(DeputyId(1)), None);
        for s in [0, 1, 2, 5, 6, 9] {
            assert_eq!(l.accept(7, s, 0, 0), Accepted::New);
        }
        assert_eq!(l.accept(7, 1, 0, 0), Accepted::Duplicate);
        assert_eq!(l.accept(7, 6, 0, 0), Accepted::Duplicate);
        assert_eq!(l.ack(DeputyId(1)).map(|a| a.through), Some(2));
        assert_eq!(l.missing(), vec![(3, 4), (7, 8)]);
        assert_eq!(l.highest(), Some(9));
        l.accept(7, 3, 0, 0);
        l.accept(7, 4, 0, 0);
        assert_eq!(l.ack(DeputyId(1)).map(|a| a.through), Some(6));
        // A restarted deputy: its new run starts at 0; the old gap is kept.
        assert_eq!(l.accept(8, 0, 0, 0), Accepted::New);
        assert_eq!((l.restarts, l.missing_before_restart), (1, 2));
        assert_eq!(
            l.ack(DeputyId(1)),
            Some(Ack {
                deputy: DeputyId(1),
                boot: 8,
                through: 0
            })
        );
        // The deputy dropped 1..=3 on board and holds 4 on: the gap settles.
        l.accept(8, 5, 4, 3);
        assert_eq!((l.abandoned, l.dropped_on_board), (3, 3));
        assert_eq!(l.missing(), vec![(4, 4)]);
        // A restarted station hears a deputy that holds 10 on and dropped
        // nothing: 0..=9 were acknowledged by its earlier run.
        let mut fresh = RecordLog::default();
        fresh.accept(8, 10, 10, 0);
        assert_eq!(
            (fresh.earlier, fresh.abandoned, fresh.missing_count()),
            (10, 0, 0)
        );
    }

    proptest! {
        /// Whatever the link loses (an outage, then random loss), a record
        /// the outbox still holds is sent again until acknowledged, so the
        /// log ends complete: every record arrived, or was dropped on board
        /// (a full buffer) and counted so.
        #[test]
        fn store_and_forward_loses_nothing_it_did_not_report(
            n in 1usize..200,
            cap in 1usize..64,
            loss in prop::collection::vec(any::<bool>(), 1..400),
            outage in 0usize..100,
        ) {
            let mut o: Outbox<()> = Outbox::new(cap);
            let mut l = RecordLog::default();
            let mut arrives = loss.into_iter().cycle();
            let mut t = 0.0;
            let send = |o: &mut Outbox<()>, l: &mut RecordLog, t: f64, down: bool, lossy: bool, arrives: &mut dyn Iterator<Item = bool>| {
                let (oldest, dropped) = (o.oldest(), o.dropped);
                for (seq, _) in o.due(t, 1.0, 8) {
                    if !down && (!lossy || arrives.next().unwrap_or(true)) {
                        l.accept(1, seq, oldest, dropped);
                    }
                }
                if !down {
                    if let Some(a) = l.ack(DeputyId(1)) { o.ack(a.through); }
                }
            };
            for i in 0..n {
                o.push(());
                send(&mut o, &mut l, t, i < outage, true, &mut arrives);
                t += 0.4;
            }
            // The link comes back for good.
            for _ in 0..(n + 100) {
                if o.is_empty() { break; }
                send(&mut o, &mut l, t, false, false, &mut arrives);
                t += 0.4;
            }
            prop_assert!(o.is_empty(), "{} still on board", o.len());
            prop_assert_eq!(l.ack(DeputyId(1)).map(|a| a.through), Some(n as u64 - 1));
            prop_assert!(l.missing().is_empty());
            prop_assert_eq!(l.received + l.abandoned, n as u64);
            prop_assert!(l.abandoned <= o.dropped);
            prop_assert_eq!(l.earlier, 0);
        }
    }
}
