//! The ground station process: radio router, telemetry sink, and the
//! operator's way to the deputies (`ground/command` queries are forwarded
//! as sequenced commands and answered with the deputy's outcome).
//!
//! A command is sent again every `links.command_resend_s` until its outcome
//! comes back or the operator's timeout passes (the deputy answers a repeat
//! with its first outcome); an outcome that comes after the timeout is still
//! recorded (`late`). A deputy heard for the first time, or back from a lost
//! link, is asked for a snapshot of its state: a restarted station rebuilds
//! its fleet state from the deputies.

use crate::state::{self, CommandRecord, DeputyDigest, RadioEvent, Sent};
use halo_link::auth::{self, RadioGate};
use halo_link::{self as link, LinkError, MalformedCounter, NetArgs, Role};
use halo_proto::command::{Answer, Command, CommandBody, CommandOutcome, NoAnswer, Outcome};
use halo_proto::downlink::{Accepted, Downlink, Record};
use halo_proto::health::{Heartbeat, LinkHealth, LinkRecord, LinkSettings, LinkState, Node};
use halo_proto::keys::Topic;
use halo_proto::operator::{new_request_id, OperatorRequest, StationAnswer, StationQuery};
use halo_proto::{decode, encode, DeputyId, Keys};
use serde::Serialize;
use std::collections::BTreeMap;
use std::future::Future;
use std::io::Write;
use std::path::Path;
use std::time::Duration;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

#[derive(Debug, thiserror::Error)]
pub enum GroundError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Keys(#[from] halo_proto::keys::KeyError),
    #[error("cannot write {path}: {reason}")]
    Write { path: String, reason: String },
    #[error("cannot reach the ground station's radio at {radio}: {reason}")]
    Unreachable { radio: String, reason: String },
    #[error("{0}")]
    Operator(String),
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct GroundReport {
    pub deputies: Vec<DeputyDigest>,
    /// Operator commands in the order they were sent.
    pub commands: Vec<CommandRecord>,
    pub malformed_messages: u64,
    /// The station's view of each ground link, with its transitions.
    pub links: Vec<LinkRecord>,
}

/// A forwarded command waiting for its deputy's answer: an operator's
/// (answered to its query) or the station's own snapshot request.
struct Pending {
    query: Option<Query>,
    snapshot: Option<&'static str>,
    sent: Sent,
    waited_ms: u32,
    deadline: tokio::time::Instant,
    next_send: tokio::time::Instant,
}

/// How long the station waits for a snapshot before giving up on it.
const SNAPSHOT_TIMEOUT_MS: u32 = 10_000;

/// Put `c` on deputy `d`'s command key.
async fn put_command(
    session: &zenoh::Session,
    keys: &Keys,
    d: DeputyId,
    c: &Command,
) -> Result<(), String> {
    let bytes = encode(c).map_err(|e| e.to_string())?;
    session
        .put(keys.command(d), bytes)
        .await
        .map_err(|e| e.to_string())
}

/// Longest wait for a deputy's answer the station accepts from an operator.
const MAX_COMMAND_TIMEOUT_MS: u32 = 60_000;

fn write_err(path: &Path, e: impl std::fmt::Display) -> GroundError {
    GroundError::Write {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Serve as the radio router and telemetry sink until `shutdown` resolves;
/// `gate` says who may connect and what each may do (`halo_link::auth`).
pub async fn run(
    net: &NetArgs,
    gate: &RadioGate,
    out: Option<&Path>,
    link_settings: LinkSettings,
    shutdown: impl Future<Output = ()>,
) -> Result<GroundReport, GroundError> {
    let keys = Keys::new(&net.mission)?;
    let mut cfg = link::config(Role::Router, &net.radio, net)?;
    match gate {
        RadioGate::Secured(dictionary) => {
            let users = auth::secure_router(&mut cfg, &keys, dictionary)?;
            let names: Vec<String> = users.iter().map(|(u, _)| u.to_string()).collect();
            tracing::info!(logins = %names.join(" "), "radio secured: logins required, each limited to its role");
        }
        RadioGate::Insecure => {
            tracing::warn!(
                "radio INSECURE (--insecure): anyone who reaches {} may command every deputy",
                net.radio
            )
        }
    }
    let session = zenoh::open(cfg).await.map_err(|e| LinkError::Open {
        what: "radio",
        endpoint: net.radio.clone(),
        reason: e.to_string(),
    })?;
    tracing::info!(endpoint = %net.radio, mission = %net.mission, "radio router up");
    let down_sub = session
        .declare_subscriber(keys.downlink_all())
        .await
        .map_err(|e| LinkError::zenoh("declare downlink subscriber", e))?;
    let live_sub = session
        .liveliness()
        .declare_subscriber(keys.radio_alive_all())
        .history(true)
        .await
        .map_err(|e| LinkError::zenoh("declare liveliness subscriber", e))?;
    let ack_sub = session
        .declare_subscriber(keys.ack_all())
        .await
        .map_err(|e| LinkError::zenoh("declare ack subscriber", e))?;
    let query_queryable = session
        .declare_queryable(keys.ground_query())
        .await
        .map_err(|e| LinkError::zenoh("declare query queryable", e))?;
    let cmd_queryable = session
        .declare_queryable(keys.ground_command_all())
        .await
        .map_err(|e| LinkError::zenoh("declare command queryable", e))?;
    // Link health: a heartbeat to every deputy, theirs heard, liveliness both ways.
    let hb_pub = session
        .declare_publisher(keys.ground_heartbeat())
        .await
        .map_err(|e| LinkError::zenoh("declare heartbeat publisher", e))?;
    let hb_sub = session
        .declare_subscriber(keys.heartbeat_all())
        .await
        .map_err(|e| LinkError::zenoh("declare heartbeat subscriber", e))?;
    let _alive = session
        .liveliness()
        .declare_token(keys.ground_alive())
        .await
        .map_err(|e| LinkError::zenoh("declare liveliness token", e))?;
    let started = tokio::time::Instant::now();
    let mut health: BTreeMap<DeputyId, LinkHealth> = BTreeMap::new();
    let mut hb_seq = 0u64;
    let mut heartbeat =
        tokio::time::interval(Duration::from_secs_f64(link_settings.heartbeat_period_s));
    heartbeat.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    // Sequence numbers start at the wall clock (µs since the epoch), so a
    // restarted station never reuses one a deputy has already applied.
    let mut seq: u64 = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(1);
    let mut pending: BTreeMap<u64, Pending> = BTreeMap::new();
    let mut commands: Vec<CommandRecord> = Vec::new();
    // Timed-out commands by seq (their index in `commands`): a late outcome is kept.
    let mut timed_out: BTreeMap<u64, usize> = BTreeMap::new();
    let resend = Duration::from_secs_f64(link_settings.command_resend_s);
    let mut sweep = tokio::time::interval(Duration::from_millis(100));
    sweep.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    // Appended to, not truncated: a restarted station keeps what the
    // earlier run wrote.
    let mut rta_log = match out {
        Some(dir) => {
            let path = dir.join("rta.jsonl");
            Some(std::io::BufWriter::new(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(&path)
                    .map_err(|e| write_err(&path, e))?,
            ))
        }
        None => None,
    };
    let mut log = match out {
        Some(dir) => {
            let path = dir.join("telemetry.jsonl");
            Some(std::io::BufWriter::new(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(&path)
                    .map_err(|e| write_err(&path, e))?,
            ))
        }
        None => None,
    };
    let malformed = MalformedCounter::new();
    let mut fleet: BTreeMap<DeputyId, DeputyDigest> = BTreeMap::new();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            s = down_sub.recv_async() => {
                let Ok(s) = s else { break };
                let key = s.key_expr().as_str().to_string();
                let d = match decode::<Downlink>(&s.payload().to_bytes()) {
                    Ok(d) => d,
                    Err(e) => { malformed.record(&key, &e); continue; }
                };
                let about = match &d.record { Record::Telemetry(t) => t.deputy, Record::Rta(e) => e.deputy };
                if keys.parse(&key) != Ok(Topic::Downlink(d.deputy)) || about != d.deputy {
                    tracing::warn!(key, deputy = %d.deputy, "record on another deputy's key; dropped");
                    continue;
                }
                let dg = DeputyDigest::of(&mut fleet, d.deputy);
                // Store and forward: a record sent again is taken once.
                if dg.records.accept(d.boot, d.seq, d.oldest, d.dropped) == Accepted::Duplicate {
                    continue;
                }
                match d.record {
                    Record::Telemetry(t) => {
                        if let Some(w) = log.as_mut() {
                            if let Ok(line) = serde_json::to_string(&t) {
                                let _ = writeln!(w, "{line}");
                            }
                        }
                        dg.telemetry_messages += 1;
                        tracing::debug!(deputy = %t.deputy, t_s = t.t_s, coverage = t.coverage_known, "telemetry");
                        dg.keep_latest(t);
                    }
                    Record::Rta(ev) => {
                        if let Some(w) = rta_log.as_mut() {
                            if let Ok(line) = serde_json::to_string(&ev) {
                                let _ = writeln!(w, "{line}");
                            }
                        }
                        if ev.intervened {
                            let because: Vec<&str> = ev.binding.iter().map(|b| b.name.as_str()).collect();
                            tracing::info!(deputy = %ev.deputy, t_s = ev.t_s, because_of = ?because, fallback = ?ev.fallback, "RTA intervened");
                        }
                        dg.rta_timeline.push(state::timeline_row(&ev));
                    }
                }
            }
            q = query_queryable.recv_async() => {
                let Ok(query) = q else { break };
                let Some(ask) = payload::<StationQuery>(&query, &malformed).await else { continue };
                let answer = match ask {
                    StationQuery::Status => StationAnswer::Status(state::fleet_status(&fleet, &health, started.elapsed().as_secs_f64())),
                    StationQuery::Timeline { deputy, since_t_s } => {
                        let (rows, left_off) = state::timeline(&fleet, deputy, since_t_s);
                        StationAnswer::Timeline { rows, left_off }
                    }
                    StationQuery::History => {
                        let (rows, left_off) = state::history(&commands, pending.values().map(|p| &p.sent));
                        StationAnswer::History { rows, left_off }
                    }
                };
                match encode(&answer) {
                    Ok(bytes) => {
                        if let Err(e) = query.reply(keys.ground_query(), bytes).await {
                            tracing::warn!(error = %e, "could not answer the operator's query");
                        }
                    }
                    Err(e) => { let _ = query.reply_err(format!("cannot encode the answer: {e}")).await; }
                }
            }
            q = cmd_queryable.recv_async() => {
                let Ok(query) = q else { break };
                let Some(req) = payload::<OperatorRequest>(&query, &malformed).await else { continue };
                // Who asks is in the key: on a secured radio only that login may query it.
                let Ok(Topic::GroundCommand(operator)) = keys.parse(query.key_expr().as_str()) else {
                    let _ = query.reply_err(format!("`{}` is not an operator's command key (halo/<mission>/ground/command/<login>)", query.key_expr())).await;
                    continue;
                };
                seq += 1;
                let sent = Sent {
                    seq,
                    request: req.request,
                    operator: operator.to_string(),
                    sent_unix_s: halo_proto::health::unix_now_s(),
                    deputy: req.deputy.0,
                    sent_at_t_s: fleet.get(&req.deputy).and_then(|d| d.last.as_ref()).map(|t| t.t_s),
                    command: req.body.clone(),
                    sends: 1,
                };
                let cmd = Command { seq, request: req.request, body: req.body };
                if let Err(reason) = put_command(&session, &keys, req.deputy, &cmd).await {
                    let record = sent.record(Outcome::NoAnswer(NoAnswer::NotSent { reason }));
                    reply_outcome(&query, &record).await;
                    commands.push(record);
                    continue;
                }
                tracing::info!(deputy = %req.deputy, seq, request = req.request, command = ?cmd.body, "operator command sent");
                let waited_ms = req.timeout_ms.clamp(1, MAX_COMMAND_TIMEOUT_MS);
                let now = tokio::time::Instant::now();
                pending.insert(seq, Pending {
                    query: Some(query),
                    snapshot: None,
                    sent,
                    waited_ms,
                    deadline: now + Duration::from_millis(waited_ms as u64),
                    next_send: now + resend,
                });
            }
            s = ack_sub.recv_async() => {
                let Ok(s) = s else { break };
                let key = s.key_expr().as_str().to_string();
                let ack = match decode::<CommandOutcome>(&s.payload().to_bytes()) {
                    Ok(a) => a,
                    Err(e) => { malformed.record(&key, &e); continue; }
                };
                if keys.parse(&key) != Ok(Topic::Ack(ack.deputy)) {
                    tracing::warn!(key, deputy = %ack.deputy, "acknowledgement on another deputy's key; dropped");
                    continue;
                }
                let Some(p) = pending.remove(&ack.seq) else {
                    // A repeat's answer, or one after the operator's timeout.
                    match timed_out.get(&ack.seq).and_then(|&i| commands.get_mut(i)) {
                        Some(r) if r.deputy == ack.deputy.0 && r.late.is_none() => {
                            tracing::info!(deputy = %ack.deputy, seq = ack.seq, outcome = ack.outcome.status(), "late outcome of a timed-out command");
                            r.late = Some(kept(ack.outcome));
                        }
                        _ => tracing::debug!(deputy = %ack.deputy, seq = ack.seq, "acknowledgement for no pending command"),
                    }
                    continue;
                };
                if p.sent.deputy != ack.deputy.0 {
                    tracing::warn!(deputy = %ack.deputy, seq = ack.seq, "acknowledgement from the wrong deputy; dropped");
                    pending.insert(ack.seq, p);
                    continue;
                }
                if let Some(cause) = p.snapshot {
                    if let Outcome::Applied(Some(Answer::Snapshot(snap))) = ack.outcome {
                        let dg = DeputyDigest::of(&mut fleet, ack.deputy);
                        state::resync(dg, *snap, cause);
                        tracing::info!(deputy = %ack.deputy, cause, "fleet state resynchronised from the deputy's snapshot");
                    } else {
                        tracing::warn!(deputy = %ack.deputy, outcome = ?ack.outcome, "snapshot not given");
                    }
                    continue;
                }
                let mut record = p.sent.record(ack.outcome);
                if let Some(q) = &p.query {
                    reply_outcome(q, &record).await;
                }
                record.outcome = kept(record.outcome);
                commands.push(record);
            }
            _ = sweep.tick() => {
                let now = tokio::time::Instant::now();
                let late: Vec<u64> = pending.iter().filter(|(_, p)| p.deadline <= now).map(|(s, _)| *s).collect();
                for s in late {
                    if let Some(p) = pending.remove(&s) {
                        let deputy = DeputyId(p.sent.deputy);
                        if p.snapshot.is_some() {
                            tracing::warn!(deputy = %deputy, seq = s, "snapshot request unanswered");
                            continue;
                        }
                        tracing::warn!(deputy = %deputy, seq = s, sends = p.sent.sends, "operator command unanswered");
                        let record = p.sent.record(Outcome::NoAnswer(NoAnswer::Timeout { deputy, waited_ms: p.waited_ms }));
                        if let Some(q) = &p.query {
                            reply_outcome(q, &record).await;
                        }
                        timed_out.insert(s, commands.len());
                        commands.push(record);
                    }
                }
                // No outcome yet: the same command (same seq and request) again.
                for (s, p) in pending.iter_mut().filter(|(_, p)| p.next_send <= now) {
                    let cmd = Command { seq: *s, request: p.sent.request, body: p.sent.command.clone() };
                    match put_command(&session, &keys, DeputyId(p.sent.deputy), &cmd).await {
                        Ok(()) => p.sent.sends += 1,
                        Err(e) => tracing::debug!(seq = *s, error = %e, "resend failed"),
                    }
                    p.next_send = now + resend;
                }
            }
            s = hb_sub.recv_async() => {
                let Ok(s) = s else { break };
                let key = s.key_expr().as_str().to_string();
                let hb = match decode::<Heartbeat>(&s.payload().to_bytes()) {
                    Ok(h) => h,
                    Err(e) => { malformed.record(&key, &e); continue; }
                };
                match (keys.parse(&key), hb.from) {
                    (Ok(Topic::Heartbeat(k)), Node::Deputy(d)) if k == d => {
                        health.entry(d).or_default().heard(hb.seq, started.elapsed().as_secs_f64());
                        let dg = DeputyDigest::of(&mut fleet, d);
                        dg.hears = hb.hears;
                        if hb.safe_mode != dg.safe_mode {
                            match hb.safe_mode {
                                true => tracing::warn!(deputy = %d, "deputy in safe mode: no sensor data, no thrust"),
                                false => tracing::info!(deputy = %d, "deputy out of safe mode"),
                            }
                        }
                        dg.safe_mode = hb.safe_mode;
                    }
                    _ => tracing::warn!(key, from = %hb.from, "heartbeat on another node's key; dropped"),
                }
            }
            _ = heartbeat.tick() => {
                let now = started.elapsed().as_secs_f64();
                let unix = halo_proto::health::unix_now_s();
                let mut resyncs = Vec::new();
                for (id, h) in health.iter_mut() {
                    let t_s = fleet.get(id).and_then(|d| d.last.as_ref()).map(|t| t.t_s);
                    let first = h.transitions.is_empty();
                    if let Some(t) = h.update(now, unix, t_s, &link_settings) {
                        match t.to {
                            LinkState::Nominal => tracing::info!(deputy = %id, from = %t.from, "ground link nominal"),
                            to => tracing::warn!(deputy = %id, from = %t.from, to = %to, cause = ?t.cause, "ground link {to}"),
                        }
                        if t.from == LinkState::Lost && t.to != LinkState::Lost {
                            resyncs.push((*id, if first { "first heard" } else { "link back" }));
                        }
                    }
                }
                // Ask each deputy just heard (again) for its state.
                for (d, cause) in resyncs {
                    seq += 1;
                    let cmd = Command { seq, request: new_request_id(), body: CommandBody::Snapshot };
                    if let Err(e) = put_command(&session, &keys, d, &cmd).await {
                        tracing::debug!(deputy = %d, error = %e, "snapshot request not sent");
                        continue;
                    }
                    let now = tokio::time::Instant::now();
                    pending.insert(seq, Pending {
                        query: None,
                        snapshot: Some(cause),
                        sent: Sent {
                            seq,
                            request: cmd.request,
                            operator: "station".to_string(),
                            sent_unix_s: halo_proto::health::unix_now_s(),
                            deputy: d.0,
                            sent_at_t_s: None,
                            command: cmd.body,
                            sends: 1,
                        },
                        waited_ms: SNAPSHOT_TIMEOUT_MS,
                        deadline: now + Duration::from_millis(SNAPSHOT_TIMEOUT_MS as u64),
                        next_send: now + resend,
                    });
                }
                let hb = Heartbeat {
                    from: Node::Ground,
                    seq: hb_seq,
                    t_s: fleet.values().filter_map(|d| d.last.as_ref().map(|t| t.t_s)).fold(0.0, f64::max),
                    hears: health.iter().filter(|(_, h)| h.state != LinkState::Lost).map(|(d, _)| Node::Deputy(*d)).collect(),
                    acks: fleet.iter().filter_map(|(id, d)| d.records.ack(*id)).collect(),
                    safe_mode: false,
                };
                hb_seq += 1;
                if let Ok(b) = encode(&hb) {
                    if let Err(e) = hb_pub.put(b).await {
                        tracing::debug!(error = %e, "heartbeat put failed");
                    }
                }
            }
            s = live_sub.recv_async() => {
                let Ok(s) = s else { break };
                if let Ok(Topic::RadioAlive(id)) = keys.parse(s.key_expr().as_str()) {
                    let up = s.kind() == SampleKind::Put;
                    health.entry(id).or_default().connection(up);
                    let d = DeputyDigest::of(&mut fleet, id);
                    d.radio_events.push(RadioEvent { last_t_s: d.last.as_ref().map(|t| t.t_s), up });
                    if up {
                        tracing::info!(deputy = %id, "deputy on the radio");
                    } else {
                        tracing::warn!(deputy = %id, "deputy off the radio");
                    }
                }
            }
        }
    }
    for (_, p) in std::mem::take(&mut pending) {
        if p.snapshot.is_some() {
            continue;
        }
        let record = p.sent.record(Outcome::NoAnswer(NoAnswer::StationStopped));
        if let Some(q) = &p.query {
            reply_outcome(q, &record).await;
        }
        commands.push(record);
    }
    for d in fleet.values_mut() {
        d.missing = d.records.missing();
        // Records sent again after a loss arrive late: the timeline in time order.
        d.rta_timeline.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    }
    let report = GroundReport {
        deputies: fleet.into_values().collect(),
        commands,
        malformed_messages: malformed.count(),
        links: health
            .iter()
            .map(|(d, h)| LinkRecord::of(Node::Ground, Node::Deputy(*d), "ground", h))
            .collect(),
    };
    if let Some(mut w) = log {
        let _ = w.flush();
    }
    if let Some(mut w) = rta_log {
        let _ = w.flush();
    }
    if let Some(dir) = out {
        let path = dir.join("ground.json");
        let text = serde_json::to_string_pretty(&report).map_err(|e| write_err(&path, e))?;
        std::fs::write(&path, text).map_err(|e| write_err(&path, e))?;
    }
    drop((
        down_sub,
        live_sub,
        ack_sub,
        cmd_queryable,
        query_queryable,
        hb_sub,
        hb_pub,
    ));
    let _ = session.close().await;
    Ok(report)
}

/// The message a query carries; a malformed one (counted) or none is
/// answered with an error, and `None`.
async fn payload<M: halo_proto::Message>(query: &Query, malformed: &MalformedCounter) -> Option<M> {
    let err = match query.payload().map(|p| decode::<M>(&p.to_bytes())) {
        Some(Ok(m)) => return Some(m),
        Some(Err(e)) => {
            malformed.record(query.key_expr().as_str(), &e);
            format!("malformed {}: {e}", M::NAME)
        }
        None => format!("a {} query without a payload", M::NAME),
    };
    let _ = query.reply_err(err).await;
    None
}

/// An outcome as the history keeps it: a journal is the operator's to keep
/// (it is a whole flight's inputs), so the history keeps only that it was
/// given, on time or late.
fn kept(outcome: Outcome) -> Outcome {
    match outcome {
        Outcome::Applied(Some(Answer::Journal(_))) => Outcome::Applied(None),
        o => o,
    }
}

/// Answer an operator's query with the outcome of its command.
async fn reply_outcome(query: &Query, r: &CommandRecord) {
    let outcome = CommandOutcome {
        deputy: DeputyId(r.deputy),
        seq: r.seq,
        outcome: r.outcome.clone(),
    };
    match encode(&outcome) {
        Ok(bytes) => {
            if let Err(e) = query.reply(query.key_expr().clone(), bytes).await {
                tracing::warn!(seq = r.seq, error = %e, "could not answer the operator");
            }
        }
        Err(e) => tracing::warn!(seq = r.seq, error = %e, "could not encode the outcome"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_proto::command::Refusal;
    use halo_proto::journal::FswJournal;

    #[test]
    fn the_history_keeps_that_a_journal_was_given_not_the_journal() {
        let j = FswJournal {
            deputy: DeputyId(1),
            controller: halo_proto::ControllerKind::Baseline,
            inputs: Vec::new(),
        };
        let given = Outcome::Applied(Some(Answer::Journal(Box::new(j))));
        assert_eq!(kept(given), Outcome::Applied(None));
        // Every other outcome is kept whole.
        let refused = Outcome::Refused(Refusal::RtaOff);
        assert_eq!(kept(refused.clone()), refused);
    }
}
