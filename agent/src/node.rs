//! The deputy process.
//!
//! ```text
//!   plant bus (dynamics router)        ground link (client of the ground router)
//!   sensors ──► decode ─► knowledge ─┐    ▲ telemetry, RTA events, acks
//!                                    ▼    │ (try_send: never blocks)
//!                               controller ─┤  commands in ▼ (between ticks)
//!   actuator ◄── encode ◄────────────┘    │
//!                                         ▼ crosslinks (own zenoh peer)
//!                                           fleet messages out and in
//! ```
//!
//! The plant loop never awaits the radio: outgoing radio traffic goes
//! through bounded queues that drop when full (counted), and the ground
//! link and the crosslinks are opened (and re-opened) by tasks of their
//! own on sessions of their own, so losing either only means the deputy
//! flies without it.

use crate::commands::{CommandEntry, OnBoard};
use crate::links::{self, CrossOut, LinkTable};
use crate::radio::{self, RadioCounters, RadioIn, RadioOut};
use halo_flight::software::{FlightSoftware, RtaStats};
use halo_link::{self as link, LinkError, MalformedCounter, NetArgs, Role};
use halo_proto::actuator::{ActuatorCommand, PlantKey};
use halo_proto::command::{Answer, CommandBody, CommandOutcome, Outcome};
use halo_proto::downlink::Record;
use halo_proto::health::{LinkRecord, LinkState, Node};
use halo_proto::sensors::Sensors;
use halo_proto::sim::SimEnd;
use halo_proto::telemetry::Telemetry;
use halo_proto::{decode, encode, ControllerKind, DeputyId, Keys};
use halo_world::scenario::{ClockMode, Scenario};
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;

#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Keys(#[from] halo_proto::keys::KeyError),
    #[error("cannot encode {0}")]
    Encode(#[from] halo_proto::wire::EncodeError),
    #[error("deputy id must be ≥ 1")]
    BadId,
    #[error(transparent)]
    Setup(#[from] halo_flight::software::SetupError),
    #[error("cannot write {path}: {reason}")]
    Report { path: String, reason: String },
    #[error("the dynamics server refused deputy {id}: it flies another scenario than the server's; {} field(s) differ:\n  {}\n(give every process the same --scenario file and --set overrides; `halo up` writes the run's to scenario.toml)", differences.len(), differences.join("\n  "))]
    ScenarioMismatch {
        id: DeputyId,
        differences: Vec<String>,
    },
}

/// How long a joining deputy waits for the server's scenario check before
/// joining without it (with a warning).
const JOIN_CHECK_PATIENCE: Duration = Duration::from_secs(5);

/// Ask the dynamics server whether this deputy's scenario is the world's:
/// refused, the deputy stops with every differing field named.
async fn check_scenario(
    id: DeputyId,
    plant: &zenoh::Session,
    keys: &Keys,
    sc: &Scenario,
) -> Result<(), AgentError> {
    let check = halo_proto::sim::JoinCheck {
        deputy: id,
        scenario_toml: sc.to_toml(),
    };
    let payload = encode(&check)?;
    let deadline = tokio::time::Instant::now() + JOIN_CHECK_PATIENCE;
    while tokio::time::Instant::now() < deadline {
        let replies = plant
            .get(keys.sim_join())
            .payload(payload.clone())
            .timeout(Duration::from_millis(1000))
            .await
            .map_err(|e| LinkError::zenoh("join check", e))?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            match decode::<halo_proto::sim::JoinVerdict>(&sample.payload().to_bytes()) {
                Ok(v) if v.accepted => return Ok(()),
                Ok(v) => {
                    return Err(AgentError::ScenarioMismatch {
                        id,
                        differences: v.differences,
                    })
                }
                Err(e) => {
                    tracing::warn!(deputy = %id, error = %e, "malformed join verdict; ignored")
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    tracing::warn!(deputy = %id, "the dynamics server did not answer the scenario check; joining unchecked");
    Ok(())
}

/// How the run ended, for the process exit log.
#[derive(Debug, Clone)]
pub struct AgentSummary {
    pub id: DeputyId,
    pub ticks: u64,
    pub end: Option<SimEnd>,
    pub malformed_messages: u64,
    pub late_fleet_messages: u64,
    pub radio_dropped: u64,
    /// Radio messages discarded because the radio was not reachable (or a
    /// put failed): never sent, not only queued too long.
    pub radio_unsent: u64,
    /// Fleet messages dropped because `from` was not the key's deputy.
    pub spoofed_fleet_messages: u64,
    pub rta: RtaStats,
    /// Set when the deputy stopped because no sensor data came for
    /// `agents.plant_lost_exit_s`: how long it had been silent, s.
    pub plant_lost_after_s: Option<f64>,
    /// Every link this deputy had, with its transitions.
    pub links: Vec<LinkRecord>,
    /// Telemetry and RTA records: numbered, left unacknowledged, dropped.
    pub records: radio::RecordsReport,
}

/// `agent-<id>.json`: what the deputy's RTA did, and what it saw of its links.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct AgentRecord {
    pub rta: RtaStats,
    pub links: Vec<LinkRecord>,
    /// When it parked because the ground was out of reach, and left again.
    #[serde(default)]
    pub ground_parks: Vec<ParkSpan>,
    /// Every ground command it acted on, once each, with its repeats.
    #[serde(default)]
    pub commands: Vec<CommandEntry>,
}

/// A stretch parked on the RTA's safe orbit because the ground link was lost.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParkSpan {
    /// Mission time it parked, s.
    pub from_t_s: f64,
    /// Mission time it left the orbit (the link was back), if it did.
    pub to_t_s: Option<f64>,
}

/// Ground link lost for `agents.ground_lost_park_s` of mission time: park;
/// the link back: leave the parking orbit. Only an established link counts:
/// a deputy that has never heard a ground station (still connecting, or
/// flying without one) flies on. (In lockstep the first heartbeat arrives
/// several hundred mission seconds in; counting that would park every
/// deputy of a fast run.)
#[derive(Debug, Default)]
struct GroundWatch {
    established: bool,
    lost_since_t_s: Option<f64>,
    parked: bool,
    parks: Vec<ParkSpan>,
}

impl GroundWatch {
    fn step(
        &mut self,
        t_s: f64,
        ground: LinkState,
        park_after_s: f64,
        fsw: &mut FlightSoftware,
        id: DeputyId,
    ) {
        if ground != LinkState::Lost {
            self.established = true;
        }
        if ground == LinkState::Lost && self.established {
            let since = *self.lost_since_t_s.get_or_insert(t_s);
            if !self.parked && t_s - since >= park_after_s {
                if fsw.park() {
                    tracing::warn!(deputy = %id, t_s, lost_for_s = t_s - since, "ground link lost for {:.0} s (agents.ground_lost_park_s): parking on the RTA's safe orbit until it is back", t_s - since);
                    self.parks.push(ParkSpan {
                        from_t_s: t_s,
                        to_t_s: None,
                    });
                    self.parked = true;
                } else {
                    // No RTA, no parking orbit: said once, then flown on.
                    tracing::warn!(deputy = %id, t_s, "ground link lost for {:.0} s, but no RTA flies (rta.set = off): nothing to park on; flying on", t_s - since);
                    self.parked = true;
                }
            }
        } else {
            self.lost_since_t_s = None;
            if self.parked {
                self.parked = false;
                if fsw.unpark() {
                    tracing::info!(deputy = %id, t_s, "ground link back: leaving the parking orbit");
                    if let Some(p) = self.parks.last_mut() {
                        p.to_t_s = Some(t_s);
                    }
                }
            }
        }
    }
}

/// Options of one deputy process.
#[derive(Debug, Clone)]
pub struct AgentOptions {
    pub id: DeputyId,
    pub controller: ControllerKind,
    /// How long to keep trying to reach the plant bus at start.
    pub plant_patience: Duration,
    /// Write `agent-<id>.json` (RTA statistics and link records) here at exit.
    pub out: Option<std::path::PathBuf>,
    /// Tags every actuator command with this deputy's origin (the server
    /// refuses untagged ones when it holds the mission secret).
    pub plant_key: Option<PlantKey>,
    /// Where this deputy's crosslinks listen and whom they connect to.
    pub crosslink: link::CrosslinkArgs,
}

/// Fly one deputy until the mission ends or `shutdown` resolves.
pub async fn run(
    opts: AgentOptions,
    sc: Scenario,
    net: &NetArgs,
    shutdown: impl Future<Output = ()>,
) -> Result<AgentSummary, AgentError> {
    if opts.id.0 == 0 {
        return Err(AgentError::BadId);
    }
    let id = opts.id;
    let keys = Keys::new(&net.mission)?;
    let malformed = Arc::new(MalformedCounter::new());

    // Plant bus: sensors in, actuator out, liveliness token last so that the
    // server only starts ticking us once we can hear it.
    let plant = link::open(
        "plant bus",
        Role::Client,
        &net.plant,
        net,
        opts.plant_patience,
    )
    .await?;
    let sensors_sub = plant
        .declare_subscriber(keys.sensors(id))
        .await
        .map_err(|e| LinkError::zenoh("declare sensors subscriber", e))?;
    let end_sub = plant
        .declare_subscriber(keys.sim_end())
        .await
        .map_err(|e| LinkError::zenoh("declare end subscriber", e))?;
    let act_pub = plant
        .declare_publisher(keys.actuator(id))
        .congestion_control(CongestionControl::Block)
        .express(true)
        .await
        .map_err(|e| LinkError::zenoh("declare actuator publisher", e))?;
    // The dynamics server checks that this deputy flies its scenario.
    check_scenario(id, &plant, &keys, &sc).await?;
    // Crosslinks before joining (see `links::open`: the neighbours hear
    // this deputy, and it them, before tick 0).
    let cross = match &opts.crosslink.crosslink {
        Some(listen) => Some(links::open(id, &keys, listen, &opts.crosslink, net).await?),
        None => {
            tracing::warn!(deputy = %id, "no --crosslink: sharing nothing with the other deputies (each is non-cooperative to this one, and this one to them)");
            None
        }
    };
    let token = plant
        .liveliness()
        .declare_token(keys.plant_alive(id))
        .await
        .map_err(|e| LinkError::zenoh("declare liveliness token", e))?;
    tracing::info!(deputy = %id, plant = %net.plant, controller = %opts.controller, "on the plant bus");

    // Radio: its own task, its own session, bounded queues both ways.
    let (out_tx, out_rx) = mpsc::channel::<RadioOut>(256);
    let (in_tx, mut in_rx) = mpsc::channel::<RadioIn>(256);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let spoofed = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let unsent = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let counters = RadioCounters {
        malformed: malformed.clone(),
        spoofed: spoofed.clone(),
        unsent: unsent.clone(),
    };
    let radio = tokio::spawn(radio::ground_link(
        id,
        keys.clone(),
        net.clone(),
        sc.links,
        radio::Io {
            out_rx,
            in_tx: in_tx.clone(),
            stop: stop_rx.clone(),
            counters: counters.clone(),
        },
    ));
    // Crosslinks: fleet messages and heartbeats on a session of their own.
    let (cross_tx, cross_rx) = mpsc::channel::<CrossOut>(64);
    let crosslinks = match cross {
        Some(x) => Some(tokio::spawn(x.run(
            id,
            keys.clone(),
            radio::Io {
                out_rx: cross_rx,
                in_tx,
                stop: stop_rx,
                counters: counters.clone(),
            },
        ))),
        None => {
            drop(cross_rx);
            None
        }
    };
    let mut links = LinkTable::new(sc.links);
    let mut heartbeat = tokio::time::interval(Duration::from_secs_f64(sc.links.heartbeat_period_s));
    heartbeat.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut last_t_s: Option<f64> = None;
    let mut ground_watch = GroundWatch::default();

    let mut fsw = FlightSoftware::new(id, opts.controller, &sc)?;
    // Its state, serialised on request (`CommandBody::Journal`, `halo ground coa`).
    fsw.keep_journal();
    let dt = sc.mission.dt_s;
    let telemetry_every = ((sc.agents.telemetry_period_s / dt).round() as u64).max(1);
    let fleet_every = ((sc.agents.fleet_period_s / dt).round() as u64).max(1);
    let mut on_board = OnBoard::default();
    // An applied override waiting for its first tick to be answered.
    let mut override_answer: Option<PendingOverride> = None;
    // The last tick answered and its command.
    let mut last_answer: Option<(u64, ActuatorCommand)> = None;
    // The latest tick's state (telemetry is built from it when it is due,
    // and when a snapshot is asked for).
    let mut latest: Option<Sensed> = None;
    let mut ticks = 0u64;
    let mut radio_dropped = 0u64;
    let mut end = None;
    let send_radio = |msg: RadioOut, dropped: &mut u64| {
        if out_tx.try_send(msg).is_err() {
            *dropped += 1;
        }
    };
    tokio::pin!(shutdown);
    // No sensor data: warn every `warn_every`, stop after `plant_lost`
    // (nothing is commanded meanwhile; the server zeroes a missing command).
    let warn_every = Duration::from_secs(10);
    let plant_lost = plant_lost_after(&sc);
    let safe_after = safe_mode_after(&sc);
    let mut last_sensor = tokio::time::Instant::now();
    let mut next_check = last_sensor + warn_every.min(plant_lost);
    let mut plant_lost_after_s = None;
    let mut heard_any = false;

    loop {
        tokio::select! {
            biased;
            _ = &mut shutdown => break,
            s = end_sub.recv_async() => match s {
                Ok(s) => match decode::<SimEnd>(&s.payload().to_bytes()) {
                    Ok(e) => {
                        tracing::info!(deputy = %id, reason = e.reason.as_str(), t_s = e.t_s, "mission ended");
                        end = Some(e);
                        break;
                    }
                    Err(e) => malformed.record(s.key_expr().as_str(), &e),
                },
                Err(_) => break,
            },
            s = sensors_sub.recv_async() => {
                let Ok(s) = s else { break };
                heard_any = true;
                last_sensor = tokio::time::Instant::now();
                next_check = last_sensor + warn_every.min(plant_lost);
                let key = s.key_expr().as_str().to_string();
                let msg = match decode::<Sensors>(&s.payload().to_bytes()) {
                    Ok(m) => m,
                    Err(e) => { malformed.record(&key, &e); continue; }
                };
                if msg.deputy != id {
                    tracing::warn!(deputy = %id, other = %msg.deputy, "sensor message for another deputy; dropped");
                    continue;
                }
                // The same tick again (a restarted server serves the tick it
                // had not closed once more): the same answer, the flight
                // software not stepped twice.
                if let Some((tick, cmd)) = &last_answer {
                    if *tick == msg.tick {
                        tracing::info!(deputy = %id, tick, "tick served again (a resumed dynamics server): same command sent again");
                        act_pub.put(encode(cmd)?).await.map_err(|e| LinkError::zenoh("put actuator", e))?;
                        continue;
                    }
                }
                let out = match fsw.step(&msg) {
                    Ok(o) => o,
                    Err(e) => {
                        tracing::warn!(deputy = %id, tick = msg.tick, error = %e, "invalid sensor reading; commanding zero this tick");
                        let mut zero = ActuatorCommand::new(id, msg.tick, [0.0; 3], [0.0; 3]);
                        if let Some(k) = &opts.plant_key { k.sign(&mut zero); }
                        act_pub.put(encode(&zero)?).await.map_err(|e| LinkError::zenoh("put actuator", e))?;
                        continue;
                    }
                };
                let mut cmd = out.command.clone();
                if let Some(k) = &opts.plant_key { k.sign(&mut cmd); }
                act_pub.put(encode(&cmd)?).await.map_err(|e| LinkError::zenoh("put actuator", e))?;
                last_answer = Some((msg.tick, cmd));
                ticks += 1;
                let obs = &out.observation;
                last_t_s = Some(obs.t_s);
                ground_watch.step(obs.t_s, links.ground.state, sc.agents.ground_lost_park_s, &mut fsw, id);
                if let Some(ev) = out.event {
                    send_radio(RadioOut::Record(Record::Rta(ev)), &mut radio_dropped);
                }
                let sensed = Sensed {
                    tick: obs.tick,
                    t_s: obs.t_s,
                    r_hill_m: msg.r_hill_m,
                    v_hill_mps: msg.v_hill_mps,
                    delta_v_used_mps: obs.delta_v_used_mps,
                };
                if obs.tick.is_multiple_of(telemetry_every) {
                    let t = telemetry(id, &sensed, &fsw, &malformed, &links);
                    send_radio(RadioOut::Record(Record::Telemetry(t)), &mut radio_dropped);
                }
                latest = Some(sensed);
                if let Some(p) = override_answer.take() {
                    let outcome = Outcome::Applied(Some(Answer::OverrideFlown(fsw.override_flown(obs.tick, obs.t_s))));
                    on_board.complete(&p.command, &outcome);
                    for seq in p.seqs {
                        send_radio(RadioOut::Ack(CommandOutcome { deputy: id, seq, outcome: outcome.clone() }), &mut radio_dropped);
                    }
                }
                if crosslinks.is_some() && obs.tick.is_multiple_of(fleet_every)
                    && cross_tx.try_send(CrossOut::Fleet(fsw.fleet_message(obs.tick))).is_err() {
                    radio_dropped += 1;
                }
            }
            m = in_rx.recv() => match m {
                Some(RadioIn::Fleet(f)) => { fsw.receive(f); }
                Some(RadioIn::GroundHeartbeat(hb)) => links.ground_heartbeat(&hb),
                Some(RadioIn::GroundConnection(up)) => links.ground.connection(up),
                Some(RadioIn::PeerHeartbeat(hb)) => {
                    if let Node::Deputy(p) = hb.from { links.peer_heartbeat(p, &hb); }
                }
                Some(RadioIn::PeerConnection(p, up)) => links.peer_connection(p, up),
                Some(RadioIn::Command(c)) => {
                    let now = latest.as_ref().map(|s| telemetry(id, s, &fsw, &malformed, &links));
                    let logged = on_board.log.len();
                    let outcome = on_board.handle(id, &c, last_t_s, &mut fsw, now.as_ref());
                    // An override applied now is answered after its first
                    // tick, with what the RTA did to it; a repeat meanwhile
                    // (a resend, or a retry under a new seq) waits for it too.
                    if let Some(p) = override_answer.as_mut().filter(|p| p.command.request == c.request) {
                        if !p.seqs.contains(&c.seq) {
                            p.seqs.push(c.seq);
                        }
                        continue;
                    }
                    let fresh = on_board.log.len() > logged;
                    if fresh && matches!(c.body, CommandBody::Override(_) | CommandBody::FlyPlan { .. }) && matches!(outcome, Outcome::Applied(None)) {
                        if let Some(p) = override_answer.take() {
                            for seq in p.seqs {
                                send_radio(RadioOut::Ack(CommandOutcome { deputy: id, seq, outcome: Outcome::Applied(None) }), &mut radio_dropped);
                            }
                        }
                        override_answer = Some(PendingOverride { seqs: vec![c.seq], command: c, by: tokio::time::Instant::now() + OVERRIDE_ANSWER_WAIT });
                        continue;
                    }
                    let outcome = CommandOutcome { deputy: id, seq: c.seq, outcome };
                    send_radio(RadioOut::Ack(outcome), &mut radio_dropped);
                }
                None => {}
            },
            _ = heartbeat.tick() => {
                // No tick flew a pending override in time (the plant is
                // silent): answer it without the RTA's verdict.
                if override_answer.as_ref().is_some_and(|p| p.by <= tokio::time::Instant::now()) {
                    if let Some(p) = override_answer.take() {
                        tracing::debug!(deputy = %id, seq = p.command.seq, "no tick flew the override in time: answered without the RTA's verdict");
                        for seq in p.seqs {
                            send_radio(RadioOut::Ack(CommandOutcome { deputy: id, seq, outcome: Outcome::Applied(None) }), &mut radio_dropped);
                        }
                    }
                }
                for (peer, t) in links.update(last_t_s) {
                    let why = serde_json::to_string(&t.cause).unwrap_or_default();
                    match t.to {
                        LinkState::Nominal => tracing::info!(deputy = %id, link = %peer, from = %t.from, cause = %why, "link nominal"),
                        _ => tracing::warn!(deputy = %id, link = %peer, from = %t.from, to = %t.to, cause = %why, "link {}", t.to),
                    }
                    // A lost crosslink: the neighbour is non-cooperative from
                    // now on (full barrier; it is still sensed on the plant
                    // bus) and its claimed viewpoint is free to re-plan.
                    if let (Node::Deputy(p), LinkState::Lost) = (peer, t.to) {
                        fsw.drop_peer(p);
                    }
                }
                let hears = links.hears();
                let t_s = last_t_s.unwrap_or(0.0);
                // Safe mode: no sensor data for a while, so no tick runs and
                // nothing is commanded (the server zeroes a missing command).
                let safe_mode = heard_any && last_sensor.elapsed() >= safe_after;
                if crosslinks.is_some() {
                    let _ = cross_tx.try_send(CrossOut::Heartbeat { t_s, hears: hears.clone(), safe_mode });
                }
                let _ = out_tx.try_send(RadioOut::Heartbeat { t_s, hears, safe_mode });
            }
            _ = tokio::time::sleep_until(next_check) => {
                let silent = last_sensor.elapsed();
                if silent >= plant_lost {
                    if heard_any {
                        tracing::error!(
                            deputy = %id,
                            silent_s = silent.as_secs_f64(),
                            "no sensor data for {:.1} s (agents.plant_lost_exit_s): the dynamics server is gone, hung or cut off; stopping (no thrust was commanded meanwhile)",
                            silent.as_secs_f64()
                        );
                    } else {
                        tracing::error!(
                            deputy = %id,
                            silent_s = silent.as_secs_f64(),
                            "no sensor data for {:.1} s (agents.plant_lost_exit_s): never heard mission `{}` on {}; is --mission right? (`halo up` prints it; it is in the run's processes.json); stopping",
                            silent.as_secs_f64(),
                            net.mission,
                            net.plant
                        );
                    }
                    plant_lost_after_s = Some(silent.as_secs_f64());
                    break;
                }
                tracing::warn!(deputy = %id, "no sensor data for {:.0} s; is the dynamics server up? (stopping after {:.0} s)", silent.as_secs_f64(), plant_lost.as_secs_f64());
                next_check = (last_sensor + plant_lost).min(tokio::time::Instant::now() + warn_every);
            }
        }
    }
    let _ = stop_tx.send(true);
    let records = match tokio::time::timeout(radio::LINGER + Duration::from_secs(2), radio).await {
        Ok(Ok(r)) => r,
        // The task did not stop in time (or panicked): nothing known acknowledged.
        _ => radio::RecordsReport::default(),
    };
    if let Some(c) = crosslinks {
        let _ = tokio::time::timeout(Duration::from_secs(2), c).await;
    }
    drop(token);
    drop((sensors_sub, end_sub, act_pub));
    let _ = plant.close().await;
    let link_records = links.records(id);
    if let Some(dir) = &opts.out {
        let path = dir.join(format!("agent-{id}.json"));
        let record = AgentRecord {
            rta: fsw.stats.clone(),
            links: link_records.clone(),
            ground_parks: ground_watch.parks.clone(),
            commands: on_board.log.clone(),
        };
        let text = serde_json::to_string_pretty(&record).unwrap_or_default();
        std::fs::write(&path, text).map_err(|e| AgentError::Report {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
    }
    Ok(AgentSummary {
        id,
        ticks,
        end,
        malformed_messages: malformed.count(),
        late_fleet_messages: fsw.knowledge.late_messages,
        radio_dropped,
        radio_unsent: unsent.load(std::sync::atomic::Ordering::Relaxed),
        spoofed_fleet_messages: spoofed.load(std::sync::atomic::Ordering::Relaxed),
        rta: fsw.stats,
        plant_lost_after_s,
        links: link_records,
        records,
    })
}

/// What a tick measured that telemetry reports.
struct Sensed {
    tick: u64,
    t_s: f64,
    r_hill_m: [f64; 3],
    v_hill_mps: [f64; 3],
    delta_v_used_mps: f64,
}

/// The deputy's telemetry at tick `s`.
fn telemetry(
    id: DeputyId,
    s: &Sensed,
    fsw: &FlightSoftware,
    malformed: &MalformedCounter,
    links: &LinkTable,
) -> Telemetry {
    Telemetry {
        deputy: id,
        tick: s.tick,
        t_s: s.t_s,
        r_hill_m: s.r_hill_m,
        v_hill_mps: s.v_hill_mps,
        delta_v_used_mps: s.delta_v_used_mps,
        points_seen_own: fsw.knowledge.own_count() as u32,
        coverage_known: fsw.knowledge.coverage(),
        controller: fsw.controller.kind,
        target_viewpoint: fsw.controller.intent().map(|i| i.viewpoint),
        late_fleet_messages: fsw.knowledge.late_messages,
        malformed_messages: malformed.count(),
        rta_interventions: fsw.stats.interventions,
        rta_last_binding: fsw
            .last_decision
            .as_ref()
            .filter(|d| d.intervened)
            .map(|d| d.binding_names())
            .unwrap_or_default(),
        links: links.views(),
        parked: fsw.rta().is_some_and(|r| r.fuel_latched()),
        policy: fsw.policy(),
        overriding: fsw.overriding.as_ref().map(|o| o.command),
    }
}

/// Longest wait for an applied override's first tick before it is
/// answered without the RTA's verdict.
const OVERRIDE_ANSWER_WAIT: Duration = Duration::from_secs(1);

/// An override applied and not yet answered: every sequence number it came
/// under (a station's resend, a retry through a restarted station) gets the
/// answer, after its first tick or by `by`.
struct PendingOverride {
    command: halo_proto::command::Command,
    seqs: Vec<u64>,
    by: tokio::time::Instant,
}

/// How long without sensor data before the deputy says it is in safe mode
/// (its heartbeats carry it; `halo ground status` shows `safe`): 2 s, never
/// less than three ticks of a slowed real-time clock.
fn safe_mode_after(sc: &Scenario) -> Duration {
    Duration::from_secs_f64(2.0f64.max(3.0 * wall_tick_s(sc)).min(1e7))
}

/// Wall seconds between ticks of a real-time clock (0 in lockstep, which
/// has no pace of its own).
fn wall_tick_s(sc: &Scenario) -> f64 {
    match sc.clock.mode {
        ClockMode::Realtime => sc.mission.dt_s / sc.clock.factor,
        ClockMode::Lockstep => 0.0,
    }
}

/// How long without sensor data before the deputy stops:
/// `agents.plant_lost_exit_s`, never less than three ticks of a slowed
/// real-time clock (realtime:0.01 ticks every 100 s, which is not a loss).
fn plant_lost_after(sc: &Scenario) -> Duration {
    Duration::from_secs_f64(
        sc.agents
            .plant_lost_exit_s
            .max(3.0 * wall_tick_s(sc))
            .min(1e7),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_an_established_ground_link_lost_for_long_parks_and_its_return_unparks() {
        let sc = Scenario::default();
        let mut fsw = FlightSoftware::new(DeputyId(1), ControllerKind::Baseline, &sc).unwrap();
        let id = DeputyId(1);
        let rta_parked = |f: &FlightSoftware| f.rta().is_some_and(|r| r.fuel_latched());
        // Never heard a station (lockstep: the first heartbeat is late): fly on.
        let mut w = GroundWatch::default();
        for t in 0..2000 {
            w.step(t as f64, LinkState::Lost, 600.0, &mut fsw, id);
        }
        assert!(!rta_parked(&fsw) && w.parks.is_empty());
        // Up, then lost: parks after 600 s of it, not before.
        w.step(2000.0, LinkState::Nominal, 600.0, &mut fsw, id);
        w.step(2001.0, LinkState::Lost, 600.0, &mut fsw, id);
        w.step(2600.0, LinkState::Lost, 600.0, &mut fsw, id);
        assert!(!rta_parked(&fsw));
        w.step(2601.0, LinkState::Lost, 600.0, &mut fsw, id);
        assert!(rta_parked(&fsw));
        // Back: leaves the orbit, and the span is closed.
        w.step(2700.0, LinkState::Degraded, 600.0, &mut fsw, id);
        assert!(!rta_parked(&fsw));
        assert_eq!(
            w.parks,
            vec![ParkSpan {
                from_t_s: 2601.0,
                to_t_s: Some(2700.0)
            }]
        );
    }

    #[test]
    fn the_plant_loss_wait_is_the_scenario_s_but_never_under_three_real_time_ticks() {
        let mut sc = Scenario::default();
        assert_eq!(plant_lost_after(&sc), Duration::from_secs(60));
        sc.clock.mode = ClockMode::Realtime;
        sc.clock.factor = 0.01; // a tick every 100 s
        assert_eq!(plant_lost_after(&sc), Duration::from_secs(300));
        sc.clock.factor = 1e-300; // bounded, never a Duration overflow
        assert_eq!(plant_lost_after(&sc), Duration::from_secs(10_000_000));
        sc.clock.factor = 10.0;
        sc.agents.plant_lost_exit_s = 2.0;
        assert_eq!(plant_lost_after(&sc), Duration::from_secs(2));
    }
}
