//! Link health on the radio: application heartbeats with sequence numbers,
//! and the per-link state each end keeps (nominal → degraded → lost).
//!
//! zenoh's liveliness tells when a connection closes (a process killed, a
//! reset, a lease expired); it does not tell when a connected peer has
//! hung, or when a link silently drops traffic for less than a lease. The
//! heartbeat does: every node sends one every `links.heartbeat_period_s`
//! from its main loop (a hung loop sends none), numbered, so the receiver
//! sees both silence and loss. A link is
//! * **nominal** while heartbeats arrive and few are missing;
//! * **degraded** when the last one is older than `degraded_after_s`, or
//!   more than `degraded_loss` of the last [`LOSS_WINDOW`] are missing;
//! * **lost** when the last one is older than `lost_after_s`, or liveliness
//!   says the connection is gone.
//!
//! Times are the receiver's own monotonic clock in seconds (wall time: the
//! network's, not the simulation's, which a lockstep run runs much faster).

use crate::keys::DeputyId;
use crate::wire::Message;
use serde::{Deserialize, Serialize};
use std::fmt;

/// One end of a radio link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Node {
    Ground,
    Deputy(DeputyId),
}

impl fmt::Display for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Node::Ground => f.write_str("ground"),
            Node::Deputy(d) => write!(f, "deputy {d}"),
        }
    }
}

/// "I am alive, this is my n-th heartbeat on this link, and these are the
/// nodes I hear."
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub from: Node,
    /// Counts up by one per heartbeat from the sender's start; a smaller
    /// number than the last one means the sender restarted.
    pub seq: u64,
    /// The sender's mission time, s (its last sensor reading; the ground's
    /// last telemetry heard), for the record.
    pub t_s: f64,
    /// The nodes whose heartbeats the sender hears now (link not lost).
    pub hears: Vec<Node>,
    /// The ground's only: the records it has of each deputy (store and
    /// forward, see `downlink`). Empty from a deputy.
    pub acks: Vec<Ack>,
    /// A deputy's only: it is in safe mode, no sensor data for a while (its
    /// dynamics server or its own sensors lost), so it commands no thrust.
    pub safe_mode: bool,
}

/// The ground's acknowledgement, carried by its heartbeat: every record of
/// `deputy`'s run `boot` numbered ≤ `through` has arrived (store and
/// forward: `downlink`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ack {
    pub deputy: DeputyId,
    pub boot: u64,
    pub through: u64,
}

impl Message for Heartbeat {
    const KIND: u8 = 11;
    const NAME: &'static str = "Heartbeat";
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkState {
    Nominal,
    Degraded,
    Lost,
}

impl LinkState {
    pub fn as_str(self) -> &'static str {
        match self {
            LinkState::Nominal => "nominal",
            LinkState::Degraded => "degraded",
            LinkState::Lost => "lost",
        }
    }
}

impl fmt::Display for LinkState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How often heartbeats go out, and when a link counts as degraded and
/// lost (scenario `[links]`). Wall-clock seconds: the network's time, not
/// the mission's, so the same settings hold in a lockstep run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkSettings {
    /// Every node sends a heartbeat on each of its links this often, s.
    pub heartbeat_period_s: f64,
    /// A link silent this long is degraded, s.
    pub degraded_after_s: f64,
    /// A link silent this long is lost, s (at once when zenoh reports the
    /// connection closed: a reset, a killed process, an expired lease).
    pub lost_after_s: f64,
    /// A link missing more than this fraction of its last 32 heartbeats is
    /// degraded.
    pub degraded_loss: f64,
    /// Telemetry and RTA records a deputy keeps on board until the ground
    /// acknowledges them; when full, the oldest is dropped (counted and
    /// reported). 10 000 is 28 h of telemetry at the default 10 s period.
    pub buffer_records: u32,
    /// The ground station sends a command again this often while no
    /// outcome has come back, s (the deputy answers a repeat with its
    /// first outcome and applies nothing twice).
    pub command_resend_s: f64,
}

impl Default for LinkSettings {
    fn default() -> Self {
        Self {
            heartbeat_period_s: 0.2,
            degraded_after_s: 0.6,
            lost_after_s: 2.0,
            degraded_loss: 0.25,
            buffer_records: 10_000,
            command_resend_s: 1.0,
        }
    }
}

/// Heartbeats over which the loss fraction is measured.
pub const LOSS_WINDOW: u64 = 32;

/// Why a link changed state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Cause {
    /// A heartbeat arrived (the first, or after silence).
    Heard,
    /// No heartbeat for this long, s.
    Silent { for_s: f64 },
    /// This fraction of the last heartbeats went missing.
    Lossy { missing: f64 },
    /// zenoh says the connection is gone (closed, reset, lease expired).
    Disconnected,
}

/// One change of a link's state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// Receiver's wall time, s since it started.
    pub wall_s: f64,
    /// The same instant as Unix time, s (to line up both ends' records and
    /// a fault's start).
    pub unix_s: f64,
    /// Receiver's mission time at the change, s, if it had one.
    pub t_s: Option<f64>,
    pub from: LinkState,
    pub to: LinkState,
    pub cause: Cause,
}

/// What one node knows of its link to one other node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkHealth {
    pub state: LinkState,
    /// Heartbeats received (duplicates not counted).
    pub heartbeats: u64,
    /// Heartbeats never received (gaps in the sequence numbers).
    pub missed: u64,
    /// Times the sender's numbering started again (it restarted).
    pub restarts: u64,
    pub transitions: Vec<Transition>,
    last_heard_s: Option<f64>,
    last_seq: Option<u64>,
    /// Received heartbeats among the last [`LOSS_WINDOW`] sequence numbers,
    /// newest in bit 0.
    window: u64,
    /// Sequence numbers the window covers (< LOSS_WINDOW right after start).
    window_len: u64,
    connected: bool,
    /// The connection went down since the last heartbeat.
    dropped: bool,
}

impl Default for LinkHealth {
    fn default() -> Self {
        Self::new()
    }
}

impl LinkHealth {
    /// A link not heard yet: lost until its first heartbeat.
    pub fn new() -> Self {
        Self {
            state: LinkState::Lost,
            heartbeats: 0,
            missed: 0,
            restarts: 0,
            transitions: Vec::new(),
            last_heard_s: None,
            last_seq: None,
            window: 0,
            window_len: 0,
            connected: true,
            dropped: false,
        }
    }

    /// Seconds since the last heartbeat at `now_s`, if one came.
    pub fn silent_s(&self, now_s: f64) -> Option<f64> {
        self.last_heard_s.map(|t| (now_s - t).max(0.0))
    }

    /// Fraction of the heartbeats in the window that did not arrive.
    pub fn missing_fraction(&self) -> f64 {
        if self.window_len == 0 {
            return 0.0;
        }
        let got = (self.window & mask(self.window_len)).count_ones() as f64;
        1.0 - got / self.window_len as f64
    }

    /// A heartbeat numbered `seq` arrived at `now_s`.
    pub fn heard(&mut self, seq: u64, now_s: f64) {
        // After a disconnection the same number again is a restart, not a duplicate.
        let reconnected = std::mem::take(&mut self.dropped);
        match self.last_seq {
            Some(last) if seq == last && !reconnected => return, // a duplicate
            Some(last) if seq <= last => {
                // The sender restarted: a fresh sequence.
                self.restarts += 1;
                self.window = 1;
                self.window_len = 1;
            }
            Some(last) => {
                let gap = seq - last;
                self.missed += gap - 1;
                if self.state == LinkState::Lost {
                    // An outage is told by silence; the loss window measures
                    // a working link, so it starts again.
                    self.window = 1;
                    self.window_len = 1;
                } else {
                    self.window = if gap >= 64 { 0 } else { self.window << gap } | 1;
                    self.window_len = (self.window_len + gap).min(LOSS_WINDOW);
                }
            }
            None => {
                self.window = 1;
                self.window_len = 1;
            }
        }
        self.last_seq = Some(seq);
        self.last_heard_s = Some(now_s);
        self.heartbeats += 1;
        self.connected = true;
    }

    /// zenoh's liveliness for the link: `false` when the connection is gone.
    pub fn connection(&mut self, up: bool) {
        self.connected = up;
        if !up {
            self.dropped = true;
            // Only heartbeats after the reconnection count.
            self.last_heard_s = None;
        }
    }

    /// Re-evaluate the state at `now_s`; returns the transition, if any
    /// (also kept in `transitions`).
    pub fn update(
        &mut self,
        now_s: f64,
        unix_s: f64,
        t_s: Option<f64>,
        th: &LinkSettings,
    ) -> Option<&Transition> {
        let silent = self.silent_s(now_s);
        let missing = self.missing_fraction();
        let (to, cause) = match silent {
            _ if !self.connected => (LinkState::Lost, Cause::Disconnected),
            None => (
                LinkState::Lost,
                Cause::Silent {
                    for_s: f64::INFINITY,
                },
            ),
            Some(s) if s > th.lost_after_s => (LinkState::Lost, Cause::Silent { for_s: s }),
            Some(s) if s > th.degraded_after_s => (LinkState::Degraded, Cause::Silent { for_s: s }),
            Some(_) if missing > th.degraded_loss => {
                (LinkState::Degraded, Cause::Lossy { missing })
            }
            Some(_) => (LinkState::Nominal, Cause::Heard),
        };
        if to == self.state {
            return None;
        }
        // Never heard, never connected: not a transition worth recording.
        if self.heartbeats == 0 && to == LinkState::Lost {
            self.state = to;
            return None;
        }
        self.transitions.push(Transition {
            wall_s: now_s,
            unix_s,
            t_s,
            from: self.state,
            to,
            cause,
        });
        self.state = to;
        self.transitions.last()
    }
}

/// Unix time now, s (0 if the clock is before 1970).
pub fn unix_now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

fn mask(len: u64) -> u64 {
    if len >= 64 {
        u64::MAX
    } else {
        (1u64 << len) - 1
    }
}

/// One link as a node reports it (telemetry, ground views).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkView {
    pub peer: Node,
    pub state: LinkState,
    /// Seconds since the peer's last heartbeat, if any came.
    pub silent_s: Option<f64>,
    /// Fraction of the last heartbeats missing.
    pub missing: f64,
}

impl LinkView {
    pub fn of(peer: Node, h: &LinkHealth, now_s: f64) -> Self {
        Self {
            peer,
            state: h.state,
            silent_s: h.silent_s(now_s),
            missing: h.missing_fraction(),
        }
    }
}

/// A node's record of one link over a run (`agent-<id>.json`,
/// `ground.json`, `summary.json` → `links`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkRecord {
    /// The node keeping this record.
    pub seen_by: Node,
    pub peer: Node,
    /// Which network: `ground` or `crosslink`.
    pub link: String,
    pub state: LinkState,
    pub heartbeats: u64,
    pub missed: u64,
    pub restarts: u64,
    pub transitions: Vec<Transition>,
}

impl LinkRecord {
    pub fn of(seen_by: Node, peer: Node, link: &str, h: &LinkHealth) -> Self {
        Self {
            seen_by,
            peer,
            link: link.to_string(),
            state: h.state,
            heartbeats: h.heartbeats,
            missed: h.missed,
            restarts: h.restarts,
            transitions: h.transitions.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TH: LinkSettings = LinkSettings {
        heartbeat_period_s: 0.2,
        degraded_after_s: 0.6,
        lost_after_s: 2.0,
        degraded_loss: 0.25,
        buffer_records: 100,
        command_resend_s: 1.0,
    };

    fn states(h: &LinkHealth) -> Vec<(LinkState, LinkState)> {
        h.transitions.iter().map(|t| (t.from, t.to)).collect()
    }

    #[test]
    fn silence_degrades_then_loses_a_link_and_a_heartbeat_restores_it() {
        let mut h = LinkHealth::new();
        assert!(
            h.update(0.0, 0.0, None, &TH).is_none(),
            "never heard: no transition"
        );
        h.heard(0, 0.1);
        assert_eq!(
            h.update(0.1, 0.0, Some(5.0), &TH).unwrap().to,
            LinkState::Nominal
        );
        // Heartbeats every 0.2 s keep it nominal.
        for k in 1..10 {
            h.heard(k, 0.1 + 0.2 * k as f64);
            assert!(h.update(0.1 + 0.2 * k as f64, 0.0, None, &TH).is_none());
        }
        let last = 0.1 + 0.2 * 9.0;
        assert!(
            h.update(last + 0.6, 0.0, None, &TH).is_none(),
            "at the threshold, not past it"
        );
        let t = h.update(last + 0.61, 0.0, None, &TH).unwrap().clone();
        assert_eq!((t.from, t.to), (LinkState::Nominal, LinkState::Degraded));
        assert!(matches!(t.cause, Cause::Silent { for_s } if (for_s - 0.61).abs() < 1e-9));
        assert_eq!(
            h.update(last + 2.01, 0.0, None, &TH).unwrap().to,
            LinkState::Lost
        );
        // The next heartbeat: nominal again; the gap's numbers count as missed…
        h.heard(20, last + 3.0);
        let t = h.update(last + 3.0, 0.0, None, &TH).unwrap().clone();
        assert_eq!(
            (t.from, t.to, t.cause),
            (LinkState::Lost, LinkState::Nominal, Cause::Heard)
        );
        assert_eq!(h.missed, 10);
        assert_eq!(
            states(&h),
            vec![
                (LinkState::Lost, LinkState::Nominal),
                (LinkState::Nominal, LinkState::Degraded),
                (LinkState::Degraded, LinkState::Lost),
                (LinkState::Lost, LinkState::Nominal),
            ]
        );
    }

    #[test]
    fn a_lossy_link_is_degraded_while_heartbeats_still_come() {
        let mut h = LinkHealth::new();
        // Every other heartbeat lost: 50 % missing, never silent for long.
        for k in 0..40u64 {
            h.heard(2 * k, 0.4 * k as f64);
            h.update(0.4 * k as f64, 0.0, None, &TH);
        }
        assert_eq!(h.state, LinkState::Degraded);
        assert!(matches!(
            h.transitions.last().unwrap().cause,
            Cause::Lossy { .. }
        ));
        assert!(
            (h.missing_fraction() - 0.5).abs() < 0.05,
            "{}",
            h.missing_fraction()
        );
        // A clean stretch of a whole window clears it.
        for k in 0..LOSS_WINDOW {
            let t = 16.0 + 0.2 * k as f64;
            h.heard(80 + k, t);
            h.update(t, 0.0, None, &TH);
        }
        assert_eq!(h.state, LinkState::Nominal);
        assert_eq!(h.missing_fraction(), 0.0);
    }

    #[test]
    fn a_closed_connection_is_lost_at_once_duplicates_and_restarts_are_counted() {
        let mut h = LinkHealth::new();
        h.heard(0, 0.0);
        h.update(0.0, 0.0, None, &TH);
        h.heard(0, 0.05); // a duplicate: ignored
        assert_eq!(h.heartbeats, 1);
        h.connection(false);
        let t = h.update(0.1, 0.0, None, &TH).unwrap().clone();
        assert_eq!((t.to, t.cause), (LinkState::Lost, Cause::Disconnected));
        // The peer restarted: its numbering starts again at 0.
        h.connection(true);
        h.heard(0, 3.0);
        assert_eq!(
            h.update(3.0, 0.0, None, &TH).unwrap().to,
            LinkState::Nominal
        );
        assert_eq!((h.restarts, h.missed, h.heartbeats), (1, 0, 2));
    }

    #[test]
    fn a_heartbeat_round_trips_on_the_wire() {
        let hb = Heartbeat {
            from: Node::Deputy(DeputyId(3)),
            seq: 41,
            t_s: 12.5,
            hears: vec![Node::Ground, Node::Deputy(DeputyId(1))],
            acks: vec![Ack {
                deputy: DeputyId(3),
                boot: 9,
                through: 40,
            }],
            safe_mode: true,
        };
        let bytes = crate::encode(&hb).unwrap();
        assert_eq!(crate::decode::<Heartbeat>(&bytes).unwrap(), hb);
    }
}
