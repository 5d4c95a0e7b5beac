//! The dynamics server process: a zenoh router for the plant bus, the
//! world, and the clock that paces it.
//!
//! * **lockstep**: at each tick the server publishes every live deputy's
//!   sensors and waits until each has answered with an actuator command for
//!   that tick, or until `clock.lockstep_timeout_ms`; a silent deputy gets
//!   zero thrust for the tick and is marked late. Same seed ⇒ same
//!   trajectory, bit for bit.
//!   **lockstep:PACE** (`clock.lockstep_pace`) is the same, no faster than
//!   PACE × the wall clock: deterministic, and slow enough to command.
//! * **realtime[:FACTOR]**: ticks follow the wall clock × factor; a deputy
//!   that has not answered misses the tick.
//!
//! In both modes a deputy that missed a tick keeps its last command for at
//! most `clock.hold_ticks` ticks (default 1), then flies zero thrust and
//! torque ([`halo_world::lockstep`]); `held_ticks` and `zeroed_ticks` in
//! its report say how often.
//!
//! Only deputy *k*'s own process may command spacecraft *k*: given the
//! mission's [`PlantSecret`], the server verifies every actuator command's
//! origin tag ([`halo_proto::actuator`]) and drops and counts the rest
//! ([`PlantBusReport`]). Without a secret the plant bus is open (warned at
//! start, `authenticated: false` in the report); `halo up` always sets one.
//! Within a tick the first accepted command for a deputy is the one flown.
//!
//! Deputies join and leave at any time: each declares a liveliness token on
//! `halo/<mission>/plant/<id>/alive`. A new id gets a spacecraft; when the
//! token goes away (process exit, SIGKILL, or lease expiry) the deputy is
//! marked lost and its spacecraft drifts on.

use halo_link::{self as link, LinkError, MalformedCounter, NetArgs, Role};
use halo_proto::actuator::{ActuatorCommand, PlantSecret};
use halo_proto::keys::Topic;
use halo_proto::sim::{DeputyProgress, EndReason, JoinCheck, JoinVerdict, SimEnd, SimStatus};
use halo_proto::{decode, encode, DeputyId, Keys};
use halo_world::lockstep::{Departure, Lockstep};
use halo_world::scenario::{ClockMode, Scenario};
use halo_world::world::{Actuation, Breaches, DeputyReport, Event, World};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::future::Future;
use std::path::Path;
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Keys(#[from] halo_proto::keys::KeyError),
    #[error("cannot encode {0}")]
    Encode(#[from] halo_proto::wire::EncodeError),
    #[error("cannot write report {path}: {reason}")]
    Report { path: String, reason: String },
    #[error(
        "no deputy joined mission `{mission}` on {plant} within clock.join_timeout_s = {waited_s} s; \
         an empty run is refused (start `halo agent --mission {mission} --plant {plant} ...`, or check \
         the deputies' --mission and --plant)"
    )]
    NoDeputy {
        mission: String,
        plant: String,
        waited_s: f64,
    },
    #[error("cannot resume from the mission journal {path}: {reason}")]
    Journal { path: String, reason: String },
}

/// Latency statistics, µs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyStats {
    pub count: usize,
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl LatencyStats {
    pub fn from_samples(mut v: Vec<f64>) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Self {
            count: v.len(),
            median_us: q(0.5),
            p99_us: q(0.99),
            max_us: v[v.len() - 1],
        }
    }
}

/// Wall-clock measurements of the loop (not deterministic).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Sensor publish → actuator command received, per deputy and tick.
    pub sensor_to_command: LatencyStats,
    /// Ticks per wall second over the run.
    pub tick_rate_hz: f64,
    pub loop_wall_time_s: f64,
    /// Actuator commands that arrived after their tick had been stepped.
    pub stale_commands: u64,
    pub malformed_messages: u64,
}

/// Who commanded the spacecraft on the plant bus.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantBusReport {
    /// Were actuator commands' origin tags checked (a mission secret set)?
    pub authenticated: bool,
    /// Commands dropped because their tag did not verify, in total and by
    /// the deputy they claimed to command.
    pub refused_commands: u64,
    pub refused_by_deputy: BTreeMap<String, u64>,
    /// Deputies refused at join because they fly another scenario (each
    /// with the fields that differ).
    #[serde(default)]
    pub refused_joins: Vec<RefusedJoin>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RefusedJoin {
    pub deputy: u32,
    pub differences: Vec<String>,
}

/// Answer every deputy's join check (`sim/join`) until the queryable
/// closes: its scenario against the world's; refusals logged and kept.
async fn serve_join_checks(
    queryable: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    keys: Keys,
    sc: Scenario,
    refused: std::sync::Arc<std::sync::Mutex<Vec<RefusedJoin>>>,
) {
    while let Ok(q) = queryable.recv_async().await {
        let check = match q.payload().map(|p| decode::<JoinCheck>(&p.to_bytes())) {
            Some(Ok(c)) => c,
            Some(Err(e)) => {
                tracing::warn!(error = %e, "malformed join check; refused");
                let _ = q.reply_err(format!("malformed join check: {e}")).await;
                continue;
            }
            None => {
                let _ = q.reply_err("join check without a payload").await;
                continue;
            }
        };
        let differences = match Scenario::from_toml(&check.scenario_toml, "the deputy's scenario") {
            Ok(theirs) => theirs.differences(&sc),
            Err(e) => vec![format!("the deputy's scenario does not parse here: {e}")],
        };
        let accepted = differences.is_empty();
        if !accepted {
            tracing::warn!(deputy = %check.deputy, differences = ?differences, "deputy refused: it flies another scenario than this server's");
            if let Ok(mut r) = refused.lock() {
                r.push(RefusedJoin {
                    deputy: check.deputy.0,
                    differences: differences.clone(),
                });
            }
        }
        let verdict = JoinVerdict {
            accepted,
            differences,
        };
        match encode(&verdict) {
            Ok(b) => {
                if let Err(e) = q.reply(keys.sim_join(), b).await {
                    tracing::warn!(error = %e, "cannot answer a join check");
                }
            }
            Err(e) => tracing::warn!("{e}"),
        }
    }
}

/// What the dynamics server knows at the end of a mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldReport {
    pub seed: u64,
    pub clock: String,
    pub model: String,
    pub tumble: String,
    pub sun_theta0_rad: f64,
    pub end_reason: EndReason,
    pub sim_time_s: f64,
    pub steps: u64,
    pub coverage_fraction: f64,
    pub points_total: usize,
    pub collisions: u32,
    /// Safety breaches on the true state, over the fleet.
    pub breaches: Breaches,
    pub events: Vec<Event>,
    pub agents: Vec<DeputyReport>,
    pub timing: Timing,
    #[serde(default)]
    pub plant_bus: PlantBusReport,
}

fn clock_label(sc: &Scenario) -> String {
    match sc.clock.mode {
        ClockMode::Lockstep => match sc.clock.lockstep_pace {
            Some(p) => format!("lockstep:{p}"),
            None => "lockstep".to_string(),
        },
        ClockMode::Realtime => format!("realtime:{}", sc.clock.factor),
    }
}

struct Bus {
    session: zenoh::Session,
    keys: Keys,
    sensors: HashMap<DeputyId, zenoh::pubsub::Publisher<'static>>,
    status: zenoh::pubsub::Publisher<'static>,
    end: zenoh::pubsub::Publisher<'static>,
}

impl Bus {
    async fn publisher(
        session: &zenoh::Session,
        key: String,
    ) -> Result<zenoh::pubsub::Publisher<'static>, LinkError> {
        session
            .declare_publisher(key)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .await
            .map_err(|e| LinkError::zenoh("declare publisher", e))
    }

    async fn send_sensors(&mut self, msg: halo_proto::sensors::Sensors) -> Result<(), ServerError> {
        let id = msg.deputy;
        if !self.sensors.contains_key(&id) {
            let p = Self::publisher(&self.session, self.keys.sensors(id)).await?;
            self.sensors.insert(id, p);
        }
        let bytes = encode(&msg)?;
        if let Some(p) = self.sensors.get(&id) {
            p.put(bytes)
                .await
                .map_err(|e| LinkError::zenoh("put sensors", e))?;
        }
        Ok(())
    }

    async fn send_status(&self, world: &World, max_time_s: f64) -> Result<(), ServerError> {
        let msg = SimStatus {
            tick: world.tick,
            t_s: world.t_s,
            max_time_s,
            coverage_fraction: world.coverage_fraction(),
            collisions: world.collisions,
            deputies: world
                .deputies()
                .map(|d| DeputyProgress {
                    id: d.id,
                    link: d.link,
                    delta_v_mps: d.delta_v_mps,
                    points_inspected: d.points_inspected,
                })
                .collect(),
        };
        self.status
            .put(encode(&msg)?)
            .await
            .map_err(|e| LinkError::zenoh("put status", e))?;
        Ok(())
    }
}

enum Wake {
    Command(zenoh::sample::Sample),
    Liveliness(zenoh::sample::Sample),
    Deadline,
    Shutdown,
    Closed,
}

/// Is deputy `id` flying in `world` (admitted, not lost)?
fn is_live(world: &World, id: DeputyId) -> bool {
    world
        .deputy(id)
        .is_some_and(|d| d.link != halo_proto::sim::DeputyLink::Lost)
}

/// The lockstep world and its journal (`out/world.journal`): a new one, or
/// with `resume` and a journal there, the world it records (true: resumed).
fn open_journal(
    sc: &Scenario,
    out: Option<&Path>,
    resume: bool,
) -> Result<(Lockstep, bool), ServerError> {
    let Some(dir) = out else {
        return Ok((Lockstep::new(sc.clone()), false));
    };
    let path = dir.join("world.journal");
    let err = |e: &dyn std::fmt::Display| ServerError::Journal {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    if resume && path.exists() {
        let bytes = std::fs::read(&path).map_err(|e| err(&e))?;
        let r = Lockstep::replay(sc, &bytes).map_err(|e| err(&e))?;
        // Keep whole ticks only, and go on from there.
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .map_err(|e| err(&e))?;
        f.set_len(r.valid_len as u64).map_err(|e| err(&e))?;
        drop(f);
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| err(&e))?;
        let mut lock = r.lock;
        lock.journal_to(Box::new(std::io::BufWriter::new(f)), None)
            .map_err(|e| err(&e))?;
        let resumed = lock.world.tick > 0 || !lock.world.live_ids().is_empty();
        tracing::info!(
            tick = lock.world.tick,
            t_s = lock.world.t_s,
            inputs = r.inputs,
            dropped_bytes = bytes.len() - r.valid_len,
            "resumed the mission from its journal"
        );
        return Ok((lock, resumed));
    }
    let f = std::fs::File::create(&path).map_err(|e| err(&e))?;
    let mut lock = Lockstep::new(sc.clone());
    lock.journal_to(Box::new(std::io::BufWriter::new(f)), Some(sc))
        .map_err(|e| err(&e))?;
    Ok((lock, false))
}

/// Run one mission until it ends; writes `out/world.json` when `out` is set.
pub async fn run(
    sc: Scenario,
    net: &NetArgs,
    out: Option<&Path>,
    secret: Option<PlantSecret>,
    resume: bool,
    shutdown: impl Future<Output = ()>,
) -> Result<WorldReport, ServerError> {
    let keys = Keys::new(&net.mission)?;
    // The world, rebuilt from the journal in `out` when resuming one.
    let (mut lock, resumed) = open_journal(&sc, out, resume)?;
    let mut plant_bus = PlantBusReport {
        authenticated: secret.is_some(),
        ..Default::default()
    };
    if secret.is_none() {
        tracing::warn!("plant bus unauthenticated: any client that reaches it can command any spacecraft (give the server the mission secret: --plant-secret-file or HALO_PLANT_SECRET; `halo up` does)");
    }
    // K_k derived once per deputy.
    let mut plant_keys = HashMap::new();
    let session = link::open("plant bus", Role::Router, &net.plant, net, Duration::ZERO).await?;
    tracing::info!(endpoint = %net.plant, mission = %net.mission, "plant bus router up");
    let act_sub = session
        .declare_subscriber(keys.actuator_all())
        .await
        .map_err(|e| LinkError::zenoh("declare actuator subscriber", e))?;
    let live_sub = session
        .liveliness()
        .declare_subscriber(keys.plant_alive_all())
        .history(true)
        .await
        .map_err(|e| LinkError::zenoh("declare liveliness subscriber", e))?;
    let join_queryable = session
        .declare_queryable(keys.sim_join())
        .await
        .map_err(|e| LinkError::zenoh("declare join queryable", e))?;
    let refused_joins = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let join_checks = tokio::spawn(serve_join_checks(
        join_queryable,
        keys.clone(),
        sc.clone(),
        refused_joins.clone(),
    ));
    let mut bus = Bus {
        status: Bus::publisher(&session, keys.sim_status()).await?,
        end: Bus::publisher(&session, keys.sim_end()).await?,
        sensors: HashMap::new(),
        session,
        keys: keys.clone(),
    };
    let malformed = MalformedCounter::new();
    tokio::pin!(shutdown);

    /// A liveliness change on the plant bus.
    enum Live {
        Up(DeputyId),
        Down(DeputyId),
    }
    let parse_live = |s: &zenoh::sample::Sample| -> Option<Live> {
        match keys.parse(s.key_expr().as_str()) {
            Ok(Topic::PlantAlive(id)) if s.kind() == SampleKind::Put => Some(Live::Up(id)),
            Ok(Topic::PlantAlive(id)) => Some(Live::Down(id)),
            other => {
                tracing::warn!(key = %s.key_expr(), ?other, "unexpected liveliness key");
                None
            }
        }
    };
    let log_admitted =
        |world: &World, admitted: Vec<(DeputyId, Result<(), halo_world::world::WorldError>)>| {
            for (id, r) in admitted {
                match r {
                    Ok(()) => tracing::info!(deputy = %id, t_s = world.t_s, "deputy joined"),
                    Err(e) => tracing::warn!(deputy = %id, "{e}"),
                }
            }
        };

    // Wait for the expected deputies so that tick 0 is the same in every run
    // (resumed: for the flying ones to be back on the plant bus).
    let expected = sc.agents.count as usize;
    let join_deadline =
        tokio::time::Instant::now() + Duration::from_secs_f64(sc.clock.join_timeout_s);
    let mut stopped = false;
    let mut back: BTreeSet<DeputyId> = BTreeSet::new();
    while resumed && !lock.world.live_ids().iter().all(|id| back.contains(id)) {
        tokio::select! {
            s = live_sub.recv_async() => match s {
                Ok(s) => match parse_live(&s) {
                    Some(Live::Up(id)) if is_live(&lock.world, id) => { back.insert(id); }
                    Some(Live::Up(id)) => lock.arrive(id),
                    Some(Live::Down(id)) => { back.remove(&id); }
                    None => {}
                },
                Err(_) => break,
            },
            _ = tokio::time::sleep_until(join_deadline) => {
                tracing::warn!(back = ?back, live = ?lock.world.live_ids(), "resumed: not every flying deputy came back within clock.join_timeout_s; the others fly on, the missing ones are lost (their spacecraft drift)");
                break;
            }
            _ = &mut shutdown => { stopped = true; break; }
        }
    }
    // A deputy whose process did not come back is gone: lost, as if its
    // liveliness had dropped (it rejoins if it appears later).
    if resumed && !stopped {
        for id in lock.world.live_ids() {
            if !back.contains(&id) && lock.depart(id) == Departure::Lost {
                tracing::warn!(deputy = %id, t_s = lock.world.t_s, "deputy lost (not back after the restart)");
            }
        }
    }
    while !resumed && lock.pending() < expected {
        tokio::select! {
            s = live_sub.recv_async() => match s {
                Ok(s) => match parse_live(&s) {
                    Some(Live::Up(id)) => lock.arrive(id),
                    Some(Live::Down(id)) => { lock.depart(id); }
                    None => {}
                },
                Err(_) => break,
            },
            _ = tokio::time::sleep_until(join_deadline) => {
                tracing::warn!(joined = lock.pending(), expected, "join timeout; starting with the deputies present");
                break;
            }
            _ = &mut shutdown => { stopped = true; break; }
        }
    }
    if !stopped && !resumed && lock.pending() == 0 {
        return Err(ServerError::NoDeputy {
            mission: net.mission.clone(),
            plant: net.plant.clone(),
            waited_s: sc.clock.join_timeout_s,
        });
    }
    let admitted = lock.admit();
    log_admitted(&lock.world, admitted);

    let max_ticks = sc.max_ticks();
    let status_every = ((sc.mission.status_period_s / sc.mission.dt_s).round() as u64).max(1);
    let timeout = Duration::from_millis(sc.clock.lockstep_timeout_ms);
    let period = Duration::from_secs_f64(sc.mission.dt_s / sc.clock.factor);
    let mut latencies: Vec<f64> =
        Vec::with_capacity((max_ticks as usize).min(1 << 22) * expected.max(1));
    let mut stale = 0u64;
    let mut commands: BTreeMap<DeputyId, Actuation> = BTreeMap::new();
    let loop_start = Instant::now();
    let mut paced_ticks = 0u64;

    let end_reason = loop {
        if stopped {
            break EndReason::Stopped;
        }
        let live = match lock.begin_tick() {
            Ok(live) => live,
            Err(reason) => break reason,
        };
        if lock.world.tick.is_multiple_of(status_every) {
            bus.send_status(&lock.world, sc.mission.max_time_s).await?;
        }
        let tick = lock.world.tick;
        let published = Instant::now();
        for id in &live {
            if let Some(msg) = lock.sense(*id) {
                bus.send_sensors(msg).await?;
            }
        }
        let mut waiting: BTreeSet<DeputyId> = live.iter().copied().collect();
        let mut answered: BTreeSet<DeputyId> = BTreeSet::new();
        let deadline = tokio::time::Instant::now()
            + match sc.clock.mode {
                ClockMode::Lockstep => timeout,
                ClockMode::Realtime => period,
            };
        let lockstep = sc.clock.mode == ClockMode::Lockstep;
        // This tick's commands only: holding a missing one is the lockstep rules' job.
        commands.clear();
        while !(lockstep && waiting.is_empty()) {
            let wake = tokio::select! {
                biased;
                _ = &mut shutdown => Wake::Shutdown,
                s = live_sub.recv_async() => s.map(Wake::Liveliness).unwrap_or(Wake::Closed),
                s = act_sub.recv_async() => s.map(Wake::Command).unwrap_or(Wake::Closed),
                _ = tokio::time::sleep_until(deadline) => Wake::Deadline,
            };
            match wake {
                Wake::Shutdown => {
                    stopped = true;
                    break;
                }
                Wake::Closed | Wake::Deadline => break,
                Wake::Liveliness(s) => match parse_live(&s) {
                    // A flying deputy back on a resumed server's bus: nothing to admit.
                    Some(Live::Up(id)) if is_live(&lock.world, id) => {}
                    Some(Live::Up(id)) => lock.arrive(id),
                    Some(Live::Down(id)) => match lock.depart(id) {
                        Departure::Lost => {
                            tracing::warn!(deputy = %id, t_s = lock.world.t_s, "deputy lost");
                            waiting.remove(&id);
                            commands.remove(&id);
                        }
                        // It left before it flew, or was already gone.
                        Departure::NeverFlew | Departure::Unknown => {}
                    },
                    None => {}
                },
                Wake::Command(s) => {
                    let key = s.key_expr().as_str().to_string();
                    let cmd = match decode::<ActuatorCommand>(&s.payload().to_bytes()) {
                        Ok(c) => c,
                        Err(e) => {
                            malformed.record(&key, &e);
                            continue;
                        }
                    };
                    if keys.parse(&key) != Ok(Topic::Actuator(cmd.deputy)) {
                        tracing::warn!(key, deputy = %cmd.deputy, "actuator command on another deputy's key; dropped");
                        continue;
                    }
                    // A command for no spacecraft of this world is stale
                    // (counted, no per-id state: a flood of made-up ids
                    // cannot grow the server's maps).
                    if lock.world.deputy(cmd.deputy).is_none() {
                        stale += 1;
                        continue;
                    }
                    if let Some(s) = &secret {
                        let k = plant_keys
                            .entry(cmd.deputy)
                            .or_insert_with(|| s.key_for(cmd.deputy));
                        if !k.verify(&cmd) {
                            plant_bus.refused_commands += 1;
                            let n = plant_bus
                                .refused_by_deputy
                                .entry(cmd.deputy.to_string())
                                .or_insert(0);
                            *n += 1;
                            if n.is_power_of_two() {
                                tracing::warn!(deputy = %cmd.deputy, refused = *n, "actuator command without the deputy's origin tag; refused (not its own process)");
                            }
                            continue;
                        }
                    }
                    if cmd.tick != tick || !live.contains(&cmd.deputy) {
                        stale += 1;
                        continue;
                    }
                    if !answered.insert(cmd.deputy) {
                        // A second accepted command for this tick: the first is flown.
                        continue;
                    }
                    latencies.push(published.elapsed().as_secs_f64() * 1e6);
                    waiting.remove(&cmd.deputy);
                    commands.insert(
                        cmd.deputy,
                        lock.world
                            .saturate(cmd.deputy, cmd.thrust_hill_n, cmd.torque_body_nm),
                    );
                }
            }
        }
        if stopped {
            break EndReason::Stopped;
        }
        if lockstep {
            for id in live.iter().filter(|id| !answered.contains(id)) {
                if is_live(&lock.world, *id) {
                    tracing::warn!(deputy = %id, tick, hold_ticks = sc.clock.hold_ticks, "no command before the lockstep timeout; last command held up to hold_ticks, then zero thrust");
                }
            }
        }
        let admitted = lock.close_tick(&live, |id| answered.contains(&id), &commands);
        log_admitted(&lock.world, admitted);
        // A paced lockstep: the same ticks, no faster than the pace (an
        // operator can keep up with it).
        if let (true, Some(pace)) = (lockstep, sc.clock.lockstep_pace) {
            paced_ticks += 1;
            let due =
                loop_start + Duration::from_secs_f64(paced_ticks as f64 * sc.mission.dt_s / pace);
            tokio::select! {
                biased;
                _ = &mut shutdown => stopped = true,
                _ = tokio::time::sleep_until(tokio::time::Instant::from_std(due)) => {}
            }
        }
    };
    let loop_wall = loop_start.elapsed().as_secs_f64();
    if let Some(e) = &lock.journal_error {
        tracing::warn!(error = %e, "the mission journal stopped being written: a restart of this run could not have resumed");
    }
    let world = lock.world;
    bus.send_status(&world, sc.mission.max_time_s).await?;
    let end = SimEnd {
        reason: end_reason,
        tick: world.tick,
        t_s: world.t_s,
    };
    bus.end
        .put(encode(&end)?)
        .await
        .map_err(|e| LinkError::zenoh("put end", e))?;
    tracing::info!(
        reason = end_reason.as_str(),
        t_s = world.t_s,
        coverage = world.coverage_fraction(),
        "mission ended"
    );

    let report = WorldReport {
        seed: sc.mission.seed,
        clock: clock_label(&sc),
        model: format!("{:?}", sc.dynamics.model).to_lowercase(),
        tumble: sc.chief.tumble.as_str().to_string(),
        sun_theta0_rad: world.sun_theta0_rad(),
        end_reason,
        sim_time_s: world.t_s,
        steps: world.tick,
        coverage_fraction: world.coverage_fraction(),
        points_total: sc.inspection.points,
        collisions: world.collisions,
        breaches: world.breaches,
        events: world.events.clone(),
        agents: world.deputy_reports(),
        timing: Timing {
            tick_rate_hz: if loop_wall > 0.0 {
                world.tick as f64 / loop_wall
            } else {
                0.0
            },
            loop_wall_time_s: loop_wall,
            sensor_to_command: LatencyStats::from_samples(latencies),
            stale_commands: stale,
            malformed_messages: malformed.count(),
        },
        plant_bus: PlantBusReport {
            refused_joins: refused_joins.lock().map(|r| r.clone()).unwrap_or_default(),
            ..plant_bus
        },
    };
    join_checks.abort();
    if let Some(dir) = out {
        let path = dir.join("world.json");
        let text = serde_json::to_string_pretty(&report).map_err(|e| ServerError::Report {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        std::fs::write(&path, text).map_err(|e| ServerError::Report {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
    }
    // Let the end message drain to the deputies before the router goes away.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let Bus {
        session,
        sensors,
        status,
        end,
        ..
    } = bus;
    drop((sensors, status, end, act_sub, live_sub));
    let _ = session.close().await;
    Ok(report)
}
