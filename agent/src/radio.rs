//! A deputy's ground link: its client session to the ground station's
//! router, carrying numbered telemetry and RTA records down (kept on board
//! until acknowledged: store and forward), command outcomes down, commands
//! up, and heartbeats both ways. Also the plumbing the ground link and the
//! crosslinks share.

use halo_link::{self as link, MalformedCounter, NetArgs};
use halo_proto::command::{Command, CommandOutcome, Outcome, Refusal};
use halo_proto::downlink::{Downlink, Outbox, Record};
use halo_proto::fleet::FleetMessage;
use halo_proto::health::{Heartbeat, Node};
use halo_proto::{decode, encode, DeputyId, Keys};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;

/// What the flight loop sends on the ground link.
pub(crate) enum RadioOut {
    /// Telemetry or an RTA event: numbered and kept until acknowledged.
    Record(Record),
    Ack(CommandOutcome),
    /// The radio task numbers it.
    Heartbeat {
        t_s: f64,
        hears: Vec<Node>,
        safe_mode: bool,
    },
}

/// An outgoing radio message; heartbeats are link probes, not data, so a
/// heartbeat never sent is not counted as a message lost.
pub(crate) trait Outgoing {
    fn is_data(&self) -> bool;
}

impl Outgoing for RadioOut {
    fn is_data(&self) -> bool {
        !matches!(self, RadioOut::Heartbeat { .. })
    }
}

pub(crate) enum RadioIn {
    Fleet(FleetMessage),
    Command(Command),
    GroundHeartbeat(Heartbeat),
    /// The ground station's liveliness: false when its connection is gone.
    GroundConnection(bool),
    PeerHeartbeat(Heartbeat),
    PeerConnection(DeputyId, bool),
}

/// What the radio tasks count: malformed messages, messages whose sender is
/// not their key's deputy, and messages discarded unsent.
#[derive(Clone)]
pub(crate) struct RadioCounters {
    pub malformed: Arc<MalformedCounter>,
    pub spoofed: Arc<AtomicU64>,
    /// Outgoing messages discarded unsent (no radio, or a failed put);
    /// records are not among them: they wait on board.
    pub unsent: Arc<AtomicU64>,
}

/// A radio task's ends: what the flight loop sends it, where it delivers,
/// the stop signal, and its counters.
pub(crate) struct Io<T> {
    pub out_rx: mpsc::Receiver<T>,
    pub in_tx: mpsc::Sender<RadioIn>,
    pub stop: tokio::sync::watch::Receiver<bool>,
    pub counters: RadioCounters,
}

/// What became of the deputy's records when the ground link task stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordsReport {
    /// Numbered and handed to the link.
    pub numbered: u64,
    /// Still on board, never acknowledged (the ground may lack them).
    pub unacknowledged: u64,
    /// Dropped on board because the buffer was full (reported to the ground).
    pub dropped: u64,
    /// Sent again after no acknowledgement came.
    pub resent: u64,
}

/// Is a fleet message's `from` the deputy whose key it arrived on? A
/// message claiming another sender (a spoofed id) is dropped: cooperation
/// is only ever granted to the sender the key names.
pub fn sender_matches_key(keys: &Keys, key: &str, msg: &FleetMessage) -> bool {
    keys.parse(key) == Ok(halo_proto::keys::Topic::Fleet(msg.from))
}

/// Empty an outgoing radio queue; how many data messages it held.
pub(crate) fn drain<T: Outgoing>(out_rx: &mut mpsc::Receiver<T>) -> u64 {
    let mut n = 0;
    while let Ok(m) = out_rx.try_recv() {
        n += u64::from(m.is_data());
    }
    n
}

/// How long a stopping deputy waits for the ground to acknowledge its
/// last records.
pub(crate) const LINGER: Duration = Duration::from_millis(1500);

/// Records resent per flush at most: a long outage's backlog goes out over
/// a few heartbeats, not in one burst that the link would drop.
const RESEND_BURST: usize = 256;

/// Empty the flight loop's queue into the on-board buffer: records are
/// kept, the rest is discarded; how many of those were data.
fn hold(out_rx: &mut mpsc::Receiver<RadioOut>, outbox: &mut Outbox<Record>) -> u64 {
    let mut discarded = 0;
    while let Ok(m) = out_rx.try_recv() {
        match m {
            RadioOut::Record(r) => {
                outbox.push(r);
            }
            other => discarded += u64::from(other.is_data()),
        }
    }
    discarded
}

/// Forget the records the ground's heartbeat acknowledges for this run.
fn take_ack(hb: &Heartbeat, id: DeputyId, boot: u64, outbox: &mut Outbox<Record>) {
    if let Some(a) = hb.acks.iter().find(|a| a.deputy == id && a.boot == boot) {
        outbox.ack(a.through);
    }
}

/// Which records a send takes.
enum Due {
    /// Never sent yet (a new record).
    Fresh,
    /// Never sent, or unacknowledged for `resend_after_s` (the timer).
    All,
}

/// Puts numbered records on the downlink.
struct Sender<'a> {
    id: DeputyId,
    boot: u64,
    started: tokio::time::Instant,
    resend_after_s: f64,
    downlink: &'a zenoh::pubsub::Publisher<'static>,
}

impl Sender<'_> {
    async fn send(&self, outbox: &mut Outbox<Record>, which: Due) {
        let now = self.started.elapsed().as_secs_f64();
        let (oldest, dropped) = (outbox.oldest(), outbox.dropped);
        let due = match which {
            Due::Fresh => outbox.fresh(now, RESEND_BURST),
            Due::All => outbox.due(now, self.resend_after_s, RESEND_BURST),
        };
        for (seq, record) in due {
            let d = Downlink {
                deputy: self.id,
                boot: self.boot,
                seq,
                dropped,
                oldest,
                record,
            };
            match encode(&d) {
                Ok(b) => {
                    if let Err(e) = self.downlink.put(b).await {
                        tracing::debug!(deputy = %self.id, error = %e, "downlink put failed");
                    }
                }
                Err(e) => tracing::warn!("{e}"),
            }
        }
    }
}

/// The ground link's task. Records wait in a bounded on-board buffer while
/// the station is unreachable (never discarded: counted if the buffer
/// overflows) and are sent in order when it is; the ground's heartbeat
/// acknowledges them.
pub(crate) async fn ground_link(
    id: DeputyId,
    keys: Keys,
    net: NetArgs,
    settings: halo_proto::health::LinkSettings,
    io: Io<RadioOut>,
) -> RecordsReport {
    let Io {
        mut out_rx,
        in_tx,
        mut stop,
        counters: RadioCounters {
            malformed, unsent, ..
        },
    } = io;
    let started = tokio::time::Instant::now();
    // This run of the process: a restarted deputy numbers from 0 again.
    let boot = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0);
    let mut outbox: Outbox<Record> = Outbox::new(settings.buffer_records as usize);
    let report = |o: &Outbox<Record>| RecordsReport {
        numbered: o.next_seq(),
        unacknowledged: o.len() as u64,
        dropped: o.dropped,
        resent: o.resent,
    };
    // Unacknowledged for this long: sent again (several heartbeats, so a
    // slow acknowledgement is not taken for a loss).
    let resend_after_s = (5.0 * settings.heartbeat_period_s).max(1.0);
    // Keep trying to reach the station; records wait on board meanwhile,
    // anything else is discarded and counted.
    let mut warned = 0u64;
    let mut refusals = 0u64;
    let session = loop {
        let attempt = link::open_radio(&net, Duration::from_millis(500));
        tokio::select! {
            _ = stop.changed() => {
                unsent.fetch_add(hold(&mut out_rx, &mut outbox), Ordering::Relaxed);
                return report(&outbox);
            }
            s = attempt => match s {
                Ok(s) => break s,
                Err(e) => {
                    if matches!(e, link::LinkError::Refused { .. }) {
                        refusals += 1;
                        // Logged at 1, 2, 4, … refusals: visible, not a flood.
                        if refusals.is_power_of_two() {
                            tracing::warn!(deputy = %id, refusals, error = %e, "the ground link's endpoint answers but opens no session; flying alone (check --radio-login)");
                        }
                    }
                    tracing::debug!(deputy = %id, error = %e, "radio not reachable; flying alone");
                    unsent.fetch_add(hold(&mut out_rx, &mut outbox), Ordering::Relaxed);
                    let held = outbox.len() as u64 + outbox.dropped;
                    // Logged at 1, 2, 4, … times the first count: visible, not a flood.
                    if held > 0 && (warned == 0 || held >= 2 * warned) {
                        warned = held;
                        tracing::warn!(deputy = %id, radio = %net.radio, on_board = outbox.len(), dropped = outbox.dropped, "radio not reachable; flying alone, keeping records on board");
                    }
                }
            }
        }
    };
    let declared = async {
        let downlink = session.declare_publisher(keys.downlink(id)).await?;
        // Blocking, not dropping, when the link's queue is full: an outcome
        // is small, but a journal (`coa`) is a whole flight's inputs, sent
        // in fragments, and one dropped fragment would lose all of it.
        let ack = session
            .declare_publisher(keys.ack(id))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await?;
        let cmd_sub = session.declare_subscriber(keys.command(id)).await?;
        let heartbeat = session.declare_publisher(keys.heartbeat(id)).await?;
        let ground_hb = session.declare_subscriber(keys.ground_heartbeat()).await?;
        let ground_alive = session
            .liveliness()
            .declare_subscriber(keys.ground_alive())
            .history(true)
            .await?;
        let token = session
            .liveliness()
            .declare_token(keys.radio_alive(id))
            .await?;
        Ok::<_, zenoh::Error>((
            downlink,
            ack,
            cmd_sub,
            heartbeat,
            ground_hb,
            ground_alive,
            token,
        ))
    }
    .await;
    let (downlink, ack, cmd_sub, heartbeat, ground_hb, ground_alive, _token) = match declared {
        Ok(d) => d,
        Err(e) => {
            tracing::warn!(deputy = %id, error = %e, "radio declarations failed; flying alone");
            return report(&outbox);
        }
    };
    tracing::info!(deputy = %id, radio = %net.radio, "on the radio");
    let mut hb_seq = 0u64;
    let mut resend = tokio::time::interval(Duration::from_secs_f64(settings.heartbeat_period_s));
    resend.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let sender = Sender {
        id,
        boot,
        started,
        resend_after_s,
        downlink: &downlink,
    };
    sender.send(&mut outbox, Due::All).await;
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            _ = resend.tick() => sender.send(&mut outbox, Due::All).await,
            m = out_rx.recv() => {
                let Some(m) = m else { break };
                let res = match m {
                    RadioOut::Record(r) => {
                        outbox.push(r);
                        // The new record only; resends wait for the timer.
                        sender.send(&mut outbox, Due::Fresh).await;
                        continue;
                    }
                    RadioOut::Ack(a) => match encode(&a) { Ok(b) => ack.put(b).await, Err(e) => { tracing::warn!("{e}"); Ok(()) } },
                    RadioOut::Heartbeat { t_s, hears, safe_mode } => {
                        let hb = Heartbeat { from: Node::Deputy(id), seq: hb_seq, t_s, hears, acks: Vec::new(), safe_mode };
                        hb_seq += 1;
                        match encode(&hb) {
                            Ok(b) => if let Err(e) = heartbeat.put(b).await { tracing::debug!(deputy = %id, error = %e, "heartbeat put failed"); },
                            Err(e) => tracing::warn!("{e}"),
                        }
                        continue;
                    }
                };
                if let Err(e) = res {
                    unsent.fetch_add(1, Ordering::Relaxed);
                    tracing::debug!(deputy = %id, error = %e, "radio put failed");
                }
            }
            s = ground_hb.recv_async() => {
                let Ok(s) = s else { break };
                match decode::<Heartbeat>(&s.payload().to_bytes()) {
                    Ok(hb) if hb.from == Node::Ground => {
                        take_ack(&hb, id, boot, &mut outbox);
                        let _ = in_tx.try_send(RadioIn::GroundHeartbeat(hb));
                    }
                    Ok(hb) => tracing::warn!(deputy = %id, from = %hb.from, "ground heartbeat from another node; dropped"),
                    Err(e) => malformed.record(s.key_expr().as_str(), &e),
                }
            }
            s = ground_alive.recv_async() => {
                let Ok(s) = s else { break };
                let _ = in_tx.try_send(RadioIn::GroundConnection(s.kind() == zenoh::sample::SampleKind::Put));
            }
            s = cmd_sub.recv_async() => {
                let Ok(s) = s else { break };
                match decode::<Command>(&s.payload().to_bytes()) {
                    Ok(c) => {
                        // A command is never lost without an answer: if the
                        // flight loop's queue is full, say so at once.
                        if let Err(mpsc::error::TrySendError::Full(RadioIn::Command(c))) = in_tx.try_send(RadioIn::Command(c)) {
                            tracing::warn!(deputy = %id, seq = c.seq, "command queue full; answering busy");
                            let busy = CommandOutcome { deputy: id, seq: c.seq, outcome: Outcome::Refused(Refusal::Busy) };
                            if let Ok(b) = encode(&busy) {
                                if let Err(e) = ack.put(b).await {
                                    tracing::debug!(deputy = %id, error = %e, "radio put failed");
                                }
                            }
                        }
                    }
                    Err(e) => malformed.record(s.key_expr().as_str(), &e),
                }
            }
        }
    }
    // What is still queued at the stop joins the records on board; then a
    // short wait for the ground to acknowledge them (the mission's last
    // records go out just before its end).
    unsent.fetch_add(hold(&mut out_rx, &mut outbox), Ordering::Relaxed);
    let linger = tokio::time::sleep(LINGER);
    tokio::pin!(linger);
    sender.send(&mut outbox, Due::All).await;
    while !outbox.is_empty() {
        tokio::select! {
            _ = &mut linger => break,
            _ = resend.tick() => sender.send(&mut outbox, Due::All).await,
            s = ground_hb.recv_async() => {
                let Ok(s) = s else { break };
                if let Ok(hb) = decode::<Heartbeat>(&s.payload().to_bytes()) {
                    if hb.from == Node::Ground {
                        take_ack(&hb, id, boot, &mut outbox);
                    }
                }
            }
        }
    }
    let _ = session.close().await;
    report(&outbox)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_message_is_accepted_only_from_the_deputy_its_key_names() {
        let keys = Keys::new("t").unwrap();
        let msg = |from: u32| FleetMessage {
            from: DeputyId(from),
            tick: 0,
            intent: None,
            seen_points: Vec::new(),
            rta: None,
        };
        assert!(sender_matches_key(&keys, &keys.fleet(DeputyId(2)), &msg(2)));
        // Deputy 3's key (or any radio client on it) claiming to be deputy 2.
        assert!(!sender_matches_key(
            &keys,
            &keys.fleet(DeputyId(3)),
            &msg(2)
        ));
        assert!(!sender_matches_key(
            &keys,
            &keys.downlink(DeputyId(2)),
            &msg(2)
        ));
        assert!(!sender_matches_key(
            &keys,
            "halo/other/radio/fleet/2",
            &msg(2)
        ));
    }
}
