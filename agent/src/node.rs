//! The deputy process.
//!
//! ```text
//!   plant bus (dynamics router)            radio (ground router)
//!   sensors ──► decode ─► knowledge ─┐        ▲ telemetry, fleet out
//!                                    ▼        │ (try_send: never blocks)
//!                               controller ───┤
//!   actuator ◄── encode ◄────────────┘        │ fleet in, commands in
//!                                             ▼ (applied between ticks)
//! ```
//!
//! The plant loop never awaits the radio: outgoing radio traffic goes
//! through a bounded queue that drops when full, and the radio session is
//! opened (and re-opened) by its own task, so a dead radio only means the
//! deputy flies alone.

use halo_flight::software::{FlightSoftware, RtaStats};
use halo_link::{self as link, LinkError, MalformedCounter, NetArgs, Role};
use halo_proto::actuator::{ActuatorCommand, PlantKey};
use halo_proto::command::{Command, CommandOutcome, Outcome, Refusal};
use halo_proto::fleet::FleetMessage;
use halo_proto::sensors::Sensors;
use halo_proto::sim::SimEnd;
use halo_proto::telemetry::{RtaEvent, Telemetry};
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
}

enum RadioOut {
    Telemetry(Telemetry),
    Fleet(FleetMessage),
    Rta(RtaEvent),
    Ack(CommandOutcome),
}

enum RadioIn {
    Fleet(FleetMessage),
    Command(Command),
}

/// Options of one deputy process.
#[derive(Debug, Clone)]
pub struct AgentOptions {
    pub id: DeputyId,
    pub controller: ControllerKind,
    /// How long to keep trying to reach the plant bus at start.
    pub plant_patience: Duration,
    /// Write `agent-<id>.json` (RTA statistics) here at exit.
    pub out: Option<std::path::PathBuf>,
    /// Tags every actuator command with this deputy's origin (the server
    /// refuses untagged ones when it holds the mission secret).
    pub plant_key: Option<PlantKey>,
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
    let radio = tokio::spawn(radio_task(
        id,
        keys.clone(),
        net.clone(),
        out_rx,
        in_tx,
        stop_rx,
        RadioCounters {
            malformed: malformed.clone(),
            spoofed: spoofed.clone(),
            unsent: unsent.clone(),
        },
    ));

    let mut fsw = FlightSoftware::new(id, opts.controller, &sc)?;
    let dt = sc.mission.dt_s;
    let telemetry_every = ((sc.agents.telemetry_period_s / dt).round() as u64).max(1);
    let fleet_every = ((sc.agents.fleet_period_s / dt).round() as u64).max(1);
    let mut last_cmd_seq: Option<u64> = None;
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
                ticks += 1;
                let obs = &out.observation;
                if let Some(ev) = out.event {
                    send_radio(RadioOut::Rta(ev), &mut radio_dropped);
                }
                if obs.tick.is_multiple_of(telemetry_every) {
                    let intent = fsw.controller.intent();
                    send_radio(RadioOut::Telemetry(Telemetry {
                        deputy: id,
                        tick: obs.tick,
                        t_s: obs.t_s,
                        r_hill_m: msg.r_hill_m,
                        v_hill_mps: msg.v_hill_mps,
                        delta_v_used_mps: obs.delta_v_used_mps,
                        points_seen_own: fsw.knowledge.own_count() as u32,
                        coverage_known: fsw.knowledge.coverage(),
                        controller: fsw.controller.kind,
                        target_viewpoint: intent.map(|i| i.viewpoint),
                        late_fleet_messages: fsw.knowledge.late_messages,
                        malformed_messages: malformed.count(),
                        rta_interventions: fsw.stats.interventions,
                        rta_last_binding: fsw.last_decision.as_ref().filter(|d| d.intervened).map(|d| d.binding_names()).unwrap_or_default(),
                    }), &mut radio_dropped);
                }
                if obs.tick.is_multiple_of(fleet_every) {
                    send_radio(RadioOut::Fleet(fsw.fleet_message(obs.tick)), &mut radio_dropped);
                }
            }
            m = in_rx.recv() => match m {
                Some(RadioIn::Fleet(f)) => { fsw.knowledge.receive(f); }
                Some(RadioIn::Command(c)) => {
                    let outcome = match last_cmd_seq {
                        Some(last) if c.seq <= last => {
                            tracing::debug!(deputy = %id, seq = c.seq, "duplicate command ignored");
                            Outcome::Refused(Refusal::Duplicate { seq: c.seq, last_applied: last })
                        }
                        _ => {
                            last_cmd_seq = Some(c.seq);
                            match fsw.apply(&c.body) {
                                Ok(answer) => {
                                    tracing::info!(deputy = %id, seq = c.seq, command = ?c.body, "ground command applied");
                                    Outcome::Applied(answer)
                                }
                                Err(refusal) => {
                                    tracing::warn!(deputy = %id, seq = c.seq, command = ?c.body, reason = %refusal, "ground command refused");
                                    Outcome::Refused(refusal)
                                }
                            }
                        }
                    };
                    let outcome = CommandOutcome { deputy: id, seq: c.seq, outcome };
                    send_radio(RadioOut::Ack(outcome), &mut radio_dropped);
                }
                None => {}
            },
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
    let _ = tokio::time::timeout(Duration::from_secs(2), radio).await;
    drop(token);
    drop((sensors_sub, end_sub, act_pub));
    let _ = plant.close().await;
    if let Some(dir) = &opts.out {
        let path = dir.join(format!("agent-{id}.json"));
        let text = serde_json::to_string_pretty(&fsw.stats).unwrap_or_default();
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
    })
}

/// What the radio task counts: malformed messages, and fleet messages whose
/// sender is not their key's deputy.
struct RadioCounters {
    malformed: Arc<MalformedCounter>,
    spoofed: Arc<std::sync::atomic::AtomicU64>,
    /// Outgoing messages discarded unsent (no radio, or a failed put).
    unsent: Arc<std::sync::atomic::AtomicU64>,
}

/// Is a fleet message's `from` the deputy whose key it arrived on? A
/// message claiming another sender (a spoofed id) is dropped: cooperation
/// is only ever granted to the sender the key names.
pub fn sender_matches_key(keys: &Keys, key: &str, msg: &FleetMessage) -> bool {
    keys.parse(key) == Ok(halo_proto::keys::Topic::Fleet(msg.from))
}

/// How long without sensor data before the deputy stops:
/// `agents.plant_lost_exit_s`, never less than three ticks of a slowed
/// real-time clock (realtime:0.01 ticks every 100 s, which is not a loss).
fn plant_lost_after(sc: &Scenario) -> Duration {
    let tick_s = match sc.clock.mode {
        ClockMode::Realtime => sc.mission.dt_s / sc.clock.factor,
        ClockMode::Lockstep => 0.0,
    };
    Duration::from_secs_f64(sc.agents.plant_lost_exit_s.max(3.0 * tick_s).min(1e7))
}

/// Empty the outgoing radio queue; how many messages it held.
fn drain(out_rx: &mut mpsc::Receiver<RadioOut>) -> u64 {
    let mut n = 0;
    while out_rx.try_recv().is_ok() {
        n += 1;
    }
    n
}

async fn radio_task(
    id: DeputyId,
    keys: Keys,
    net: NetArgs,
    mut out_rx: mpsc::Receiver<RadioOut>,
    in_tx: mpsc::Sender<RadioIn>,
    mut stop: tokio::sync::watch::Receiver<bool>,
    counters: RadioCounters,
) {
    let RadioCounters {
        malformed,
        spoofed,
        unsent,
    } = counters;
    // Keep trying to reach the radio router; drain outgoing traffic meanwhile
    // (counted: nothing is lost silently).
    let mut warned = 0u64;
    let session = loop {
        tokio::select! {
            _ = stop.changed() => {
                // What is still queued at the stop was never sent either.
                unsent.fetch_add(drain(&mut out_rx), std::sync::atomic::Ordering::Relaxed);
                return;
            }
            s = link::open("radio", Role::Client, &net.radio, &net, Duration::from_millis(500)) => match s {
                Ok(s) => break s,
                Err(e) => {
                    tracing::debug!(deputy = %id, error = %e, "radio not reachable; flying alone");
                    let n = drain(&mut out_rx);
                    if n > 0 {
                        let total = unsent.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
                        // Logged at 1, 2, 4, … times the first count: visible, not a flood.
                        if warned == 0 || total >= 2 * warned {
                            warned = total;
                            tracing::warn!(deputy = %id, radio = %net.radio, unsent = total, "radio not reachable; flying alone, radio messages discarded unsent");
                        }
                    }
                }
            }
        }
    };
    let declared = async {
        let telemetry = session.declare_publisher(keys.telemetry(id)).await?;
        let fleet = session.declare_publisher(keys.fleet(id)).await?;
        let rta = session.declare_publisher(keys.rta(id)).await?;
        let ack = session.declare_publisher(keys.ack(id)).await?;
        let fleet_sub = session.declare_subscriber(keys.fleet_all()).await?;
        let cmd_sub = session.declare_subscriber(keys.command(id)).await?;
        let token = session
            .liveliness()
            .declare_token(keys.radio_alive(id))
            .await?;
        Ok::<_, zenoh::Error>((telemetry, fleet, rta, ack, fleet_sub, cmd_sub, token))
    }
    .await;
    let (telemetry, fleet, rta, ack, fleet_sub, cmd_sub, _token) = match declared {
        Ok(d) => d,
        Err(e) => {
            tracing::warn!(deputy = %id, error = %e, "radio declarations failed; flying alone");
            return;
        }
    };
    tracing::info!(deputy = %id, radio = %net.radio, "on the radio");
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            m = out_rx.recv() => {
                let Some(m) = m else { break };
                let res = match m {
                    RadioOut::Telemetry(t) => match encode(&t) { Ok(b) => telemetry.put(b).await, Err(e) => { tracing::warn!("{e}"); Ok(()) } },
                    RadioOut::Fleet(f) => match encode(&f) { Ok(b) => fleet.put(b).await, Err(e) => { tracing::warn!("{e}"); Ok(()) } },
                    RadioOut::Rta(r) => match encode(&r) { Ok(b) => rta.put(b).await, Err(e) => { tracing::warn!("{e}"); Ok(()) } },
                    RadioOut::Ack(a) => match encode(&a) { Ok(b) => ack.put(b).await, Err(e) => { tracing::warn!("{e}"); Ok(()) } },
                };
                if let Err(e) = res {
                    unsent.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    tracing::debug!(deputy = %id, error = %e, "radio put failed");
                }
            }
            s = fleet_sub.recv_async() => {
                let Ok(s) = s else { break };
                let key = s.key_expr().as_str();
                match decode::<FleetMessage>(&s.payload().to_bytes()) {
                    Ok(f) if f.from == id => {}
                    Ok(f) if !sender_matches_key(&keys, key, &f) => {
                        let n = spoofed.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                        if n <= 10 || n.is_multiple_of(100) {
                            tracing::warn!(deputy = %id, key, from = %f.from, count = n, "fleet message claims another sender than its key; dropped");
                        }
                    }
                    Ok(f) => { let _ = in_tx.try_send(RadioIn::Fleet(f)); }
                    Err(e) => malformed.record(key, &e),
                }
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
    let _ = session.close().await;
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
            &keys.telemetry(DeputyId(2)),
            &msg(2)
        ));
        assert!(!sender_matches_key(
            &keys,
            "halo/other/radio/fleet/2",
            &msg(2)
        ));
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
