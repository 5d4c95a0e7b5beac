//! The local launcher: start a whole mission as separate processes
//! (dynamics server, ground station, N deputies) on this machine, follow
//! it, stop it in order, and combine what every process wrote into
//! `summary.json`.
//!
//!
//! ```text
//!            plant bus (tcp/127.0.0.1:P)         ground links (tcp/127.0.0.1:R)
//!   ┌──────────────────────────────┐        ┌───────────────────────────┐
//!   │ halo dynamics  (router)      │        │ halo ground serve (router)│
//!   └──┬─────────┬─────────┬───────┘        └───┬──────────┬──────────┬─┘
//!      │sensors/ │         │                    │telemetry,│commands  │
//!      │actuator │         │                    │          │          │
//!   halo agent 1 ─ halo agent 2 ─ halo agent 3 …  (clients of both; and
//!        └─────── crosslinks ───────┘   each a zenoh peer on its own port,
//!                                        one connection per pair)
//! ```
//!
//! Order: dynamics, ground, agents; the dynamics server waits for all N
//! deputies before tick 0. At the end: the dynamics server announces the
//! end and writes world.json; agents exit on the announcement; the ground
//! station is stopped last. summary.json combines the world report with
//! the processes' exit states.

pub mod children;
pub mod faults;
pub mod operator;
pub mod plant_keys;
pub mod ports;

use anyhow::Context;
use children::{wait_listening, Child, Outcome};
use halo_dynamics::server::WorldReport;
use halo_flight::software::RtaStats;
use halo_link::{self as link, NetArgs, Role};
use halo_proto::sim::{EndReason, SimStatus};
use halo_proto::{decode, Keys};
use halo_world::scenario::Scenario;
use halo_world::world::{Breaches, DeputyReport, Event};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What one run of the launcher needs.
pub struct Launch {
    pub scenario: Scenario,
    pub out: PathBuf,
    pub mission: String,
    pub lease_ms: u64,
    pub progress: bool,
    /// Plant-bus mission secret; `None` draws a fresh one for this launch.
    pub plant_secret: Option<halo_proto::actuator::PlantSecret>,
    /// Put a fault-injecting relay on every radio link (so `halo fault`
    /// can cut one); implied by a fault plan with a link fault.
    pub relays: bool,
    /// Run the radio without logins or access control (`halo up
    /// --insecure`); by default each process gets a fresh login of its own
    /// in `out/auth/`.
    pub insecure: bool,
    /// Logins written before (`halo keys`, with `halo up --plant-keys`), so
    /// a deputy started by hand can log in too; `None` draws fresh ones.
    pub logins: Option<halo_link::auth::RunLogins>,
}

#[derive(Debug, Serialize)]
pub struct ProcessRecord {
    pub role: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    pub pid: u32,
    pub outcome: Outcome,
    pub log: String,
    /// Killed on purpose by a fault (not a failure).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub planned_exit: bool,
}

#[derive(Debug, Serialize)]
pub struct Summary {
    /// `inspection` or `docking` (`mission.task`).
    pub task: String,
    pub seed: u64,
    pub clock: String,
    pub model: String,
    pub tumble: String,
    pub controller: String,
    pub end_reason: EndReason,
    pub sim_time_s: f64,
    pub steps: u64,
    pub wall_time_s: f64,
    pub coverage_fraction: f64,
    pub collisions: u32,
    pub agents: Vec<DeputyReport>,
    pub events: Vec<Event>,
    pub timing: halo_dynamics::server::Timing,
    /// Plant-bus origin checks: commands refused because they did not come
    /// from the commanded deputy's own process.
    pub plant_bus: halo_dynamics::server::PlantBusReport,
    /// RTA constraint set flown.
    pub rta_set: String,
    /// Safety breaches measured by the dynamics server on the true state,
    /// over the fleet (every deputy that flew, also one that was killed).
    pub violations: Breaches,
    /// The hard ones among them (collisions, crash radius, Δv budget).
    pub hard_violations: u64,
    /// Per constraint: ticks at which its h was negative as each deputy's own
    /// RTA saw it (estimated state), summed over the deputies that left a record.
    pub rta_violations: BTreeMap<String, u64>,
    /// Per deputy: what its RTA did (interventions, fallbacks, violations, relaxations).
    pub rta: Vec<AgentRta>,
    /// Deputies that flew but left no RTA record (killed): their RTA counts
    /// are missing from `rta_violations`, not zero. Their truth is in `violations`.
    pub rta_missing: Vec<u32>,
    /// Every radio link as each end saw it (each deputy's ground link and
    /// crosslinks, the station's ground links), with its transitions
    /// (nominal / degraded / lost) and their times.
    pub links: Vec<halo_proto::health::LinkRecord>,
    /// Every fault injected (the scenario's plan, `halo fault`), with when
    /// it was applied and lifted, mission and Unix time.
    pub faults: Vec<faults::FaultRecord>,
    /// The scenario's operator plan (`[[commands]]`): each command sent
    /// through the ground station, and its outcome.
    pub commands: Vec<operator::PlannedRecord>,
    pub processes: Vec<ProcessRecord>,
    /// True when every process started by the launcher exited cleanly and
    /// no hard constraint was breached on the true state.
    pub ok: bool,
}

/// One deputy's RTA record (its `agent-<id>.json`).
#[derive(Debug, Serialize)]
pub struct AgentRta {
    pub id: u32,
    #[serde(flatten)]
    pub stats: RtaStats,
    /// Stretches it parked because its ground link was lost.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ground_parks: Vec<halo_agent::node::ParkSpan>,
}

/// `processes.json`, written once every process has started (and again
/// when a fault restarts one): how to reach the run (for an extra deputy,
/// `halo fault`, or a test that kills one).
#[derive(Serialize)]
struct ProcessesFile<'a> {
    #[serde(flatten)]
    head: &'a ProcessesHead,
    processes: Vec<ProcessRecord>,
}

#[derive(Serialize)]
struct ProcessesHead {
    mission: String,
    plant: String,
    radio: String,
    /// Deputy k's crosslink endpoint at index k−1 (a deputy started by hand
    /// connects to these with `--peer`).
    crosslinks: Vec<String>,
    /// The run's logins (`radio-operator`, `radio-observer`, …); absent
    /// when the radio is insecure.
    #[serde(skip_serializing_if = "Option::is_none")]
    auth: Option<String>,
}

fn rewrite_processes(
    out: &std::path::Path,
    head: &ProcessesHead,
    d: &Child,
    g: &Child,
    a: &[Child],
) {
    let file = ProcessesFile {
        head,
        processes: records(d, g, a),
    };
    let path = out.join("processes.json");
    match serde_json::to_string_pretty(&file) {
        // Written whole, then renamed: a reader never sees half a file.
        Ok(text) => {
            let tmp = out.join("processes.json.tmp");
            if std::fs::write(&tmp, text)
                .and_then(|_| std::fs::rename(&tmp, &path))
                .is_err()
            {
                tracing::warn!(path = %path.display(), "cannot write processes.json");
            }
        }
        Err(e) => tracing::warn!("cannot encode processes.json: {e}"),
    }
}

/// One `halo fault` request on the control socket: a JSON fault line in,
/// one JSON answer line out (`{"ok":true}` or `{"ok":false,"error":…}`).
async fn control_request(
    stream: tokio::net::UnixStream,
    injector: &mut faults::Injector,
) -> Option<(tokio::net::unix::OwnedWriteHalf, String)> {
    use tokio::io::AsyncBufReadExt;
    let (r, w) = stream.into_split();
    let mut line = String::new();
    let mut reader = tokio::io::BufReader::new(r);
    let read = tokio::time::timeout(Duration::from_secs(2), reader.read_line(&mut line)).await;
    let answer = match read {
        Ok(Ok(_)) => match serde_json::from_str::<halo_world::scenario::faults::Fault>(&line) {
            Ok(f) => match injector.inject(f) {
                Ok(()) => serde_json::json!({ "ok": true }),
                Err(e) => serde_json::json!({ "ok": false, "error": e }),
            },
            Err(e) => serde_json::json!({ "ok": false, "error": format!("not a fault: {e}") }),
        },
        _ => serde_json::json!({ "ok": false, "error": "no request within 2 s" }),
    };
    Some((w, format!("{answer}\n")))
}

fn records(dynamics: &Child, ground: &Child, agents: &[Child]) -> Vec<ProcessRecord> {
    std::iter::once(dynamics)
        .chain(std::iter::once(ground))
        .chain(agents.iter())
        .map(|c| ProcessRecord {
            role: c.role,
            id: c.id,
            pid: c.pid,
            outcome: c.outcome.clone(),
            log: c.log.display().to_string(),
            planned_exit: c.planned_exit,
        })
        .collect()
}

pub fn default_out() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    // UTC calendar date from the Unix day number (Howard Hinnant's civil_from_days).
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    PathBuf::from("runs").join(format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z-{}",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60,
        std::process::id()
    ))
}

/// Run a whole mission and write `out/summary.json`.
pub async fn launch_mission(l: &Launch) -> anyhow::Result<Summary> {
    let started = Instant::now();
    let out = &l.out;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let scenario_path = out.join("scenario.toml");
    std::fs::write(&scenario_path, l.scenario.to_toml())
        .with_context(|| format!("cannot write {}", scenario_path.display()))?;
    // Held until the mission ends (a restarted server comes back on the same plant port).
    let (plant_claim, radio_claim) = (ports::claim()?, ports::claim()?);
    let (plant_port, radio_port) = (plant_claim.port(), radio_claim.port());
    let net = NetArgs {
        mission: l.mission.clone(),
        plant: format!("tcp/127.0.0.1:{plant_port}"),
        radio: format!("tcp/127.0.0.1:{radio_port}"),
        lease_ms: l.lease_ms,
        radio_login: None,
        zenoh_cfg: Vec::new(),
    };
    let sc_arg = vec![
        "--scenario".to_string(),
        scenario_path.display().to_string(),
    ];
    let mut dyn_args = vec!["dynamics".to_string()];
    dyn_args.extend(sc_arg.clone());
    dyn_args.extend(net.to_args());
    // A restarted server (a fault plan's `dynamics restart`) resumes the
    // world from its journal in the run folder; the first start must find
    // none, or it would resume an earlier mission flown into the same --out.
    let journal = out.join("world.journal");
    if journal.exists() {
        let old = out.join("world.journal.old");
        std::fs::rename(&journal, &old).with_context(|| {
            format!(
                "cannot move the earlier mission's {} aside",
                journal.display()
            )
        })?;
        tracing::warn!(folder = %out.display(), "this folder held an earlier mission: its world journal is now world.journal.old, and this mission starts afresh");
    }
    dyn_args.extend([
        "--out".to_string(),
        out.display().to_string(),
        "--resume".to_string(),
    ]);
    // The mission secret goes to the server, each deputy gets only its own
    // key (environment, never the command line or the run folder).
    let secret = match &l.plant_secret {
        Some(s) => s.clone(),
        None => plant_keys::fresh_secret()?,
    };
    let mut dynamics = Child::spawn(
        "dynamics",
        None,
        &dyn_args,
        &[(plant_keys::SECRET_ENV, secret.to_hex())],
        &logs.join("dynamics.log"),
    )?;
    wait_listening(&mut dynamics, plant_port, Duration::from_secs(20)).await?;

    // Radio logins: fresh for this run, each process its own (0600 files).
    let n = l.scenario.agents.count;
    let logins = if l.insecure {
        tracing::warn!("radio insecure (--insecure): no logins, no access control");
        None
    } else if let Some(g) = &l.logins {
        anyhow::ensure!(
            g.deputies.len() >= n as usize,
            "{} holds radio logins for {} deputies, not {n}: `halo keys --agents {n}`",
            g.dictionary.display(),
            g.deputies.len()
        );
        Some(g.clone())
    } else {
        let dir = out.join("auth");
        let logins = halo_link::auth::RunLogins::generate(&dir, n)?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700))
            .with_context(|| format!("cannot make {} private", dir.display()))?;
        Some(logins)
    };
    let mut ground_args = vec!["ground".to_string(), "serve".to_string()];
    ground_args.extend(net.to_args());
    match &logins {
        Some(g) => ground_args.extend([
            "--radio-users".to_string(),
            g.dictionary.display().to_string(),
        ]),
        None => ground_args.push("--insecure".to_string()),
    }
    ground_args.extend(sc_arg.clone());
    ground_args.extend(["--out".to_string(), out.display().to_string()]);
    let mut ground = Child::spawn("ground", None, &ground_args, &[], &logs.join("ground.log"))?;
    wait_listening(&mut ground, radio_port, Duration::from_secs(20)).await?;

    let mut agents = Vec::new();
    // Crosslinks: deputy k listens on its own port and connects to deputies
    // 1…k−1, so every pair has exactly one connection of its own.
    let crosslink_claims: Vec<ports::PortClaim> =
        (0..n).map(|_| ports::claim()).collect::<Result<_, _>>()?;
    let crosslink_ports: Vec<u16> = crosslink_claims
        .iter()
        .map(ports::PortClaim::port)
        .collect();
    let crosslinks: Vec<String> = crosslink_ports
        .iter()
        .map(|p| format!("tcp/127.0.0.1:{p}"))
        .collect();
    // With relays, each deputy reaches the ground and its lower neighbours
    // through the relay of that link.
    let link_faults = l.scenario.faults.iter().any(|f| f.target.is_link());
    let relays = if l.relays || link_faults {
        Some(faults::Relays::start(n, radio_port, &crosslink_ports).await?)
    } else {
        None
    };
    for i in 1..=n {
        let mut a = vec!["agent".to_string(), "--id".to_string(), i.to_string()];
        a.extend(sc_arg.clone());
        let mut own = net.clone();
        own.radio_login = logins.as_ref().map(|g| g.deputies[i as usize - 1].clone());
        let peers = match &relays {
            Some(r) => {
                own.radio = r.radio_for(i).unwrap_or_else(|| net.radio.clone());
                r.peers_for(i)
            }
            None => crosslinks[..i as usize - 1].to_vec(),
        };
        a.extend(own.to_args());
        a.extend([
            "--crosslink".to_string(),
            crosslinks[i as usize - 1].clone(),
        ]);
        for p in peers {
            a.extend(["--peer".to_string(), p]);
        }
        if let Some(g) = &logins {
            a.extend(["--fleet-login".to_string(), g.fleet.display().to_string()]);
        }
        a.extend(["--out".to_string(), out.display().to_string()]);
        agents.push(Child::spawn(
            "agent",
            Some(i),
            &a,
            &[(
                plant_keys::KEY_ENV,
                secret.key_for(halo_proto::DeputyId(i)).to_hex(),
            )],
            &logs.join(format!("agent-{i}.log")),
        )?);
    }
    let procs_head = ProcessesHead {
        mission: net.mission.clone(),
        plant: net.plant.clone(),
        radio: net.radio.clone(),
        crosslinks: crosslinks.clone(),
        auth: logins
            .as_ref()
            .and_then(|g| g.operator.parent())
            // Absolute: an operator may work from another folder.
            .map(|d| std::fs::canonicalize(d).unwrap_or_else(|_| d.to_path_buf()))
            .map(|d| d.display().to_string()),
    };
    rewrite_processes(out, &procs_head, &dynamics, &ground, &agents);

    // Progress from the plant bus (harness traffic, not the radio).
    let keys = Keys::new(&net.mission)?;
    let observer = link::open(
        "plant bus",
        Role::Client,
        &net.plant,
        &net,
        Duration::from_secs(10),
    )
    .await?;
    let status_sub = observer
        .declare_subscriber(keys.sim_status())
        .await
        .map_err(|e| anyhow::anyhow!("cannot subscribe to status: {e}"))?;
    let bar = if l.progress {
        let b = ProgressBar::new(l.scenario.mission.max_time_s.ceil() as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} t={pos}/{len} s  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    if l.progress {
        bar.println(format!(
            "operator: halo ground status --run {}   (or --mission {} --radio {})",
            out.display(),
            net.mission,
            net.radio
        ));
    }
    let lockstep = l.scenario.clock.mode == halo_world::scenario::ClockMode::Lockstep;
    let mut injector = faults::Injector::new(
        &l.scenario.faults,
        relays,
        n,
        (!lockstep).then(|| 1.0 / l.scenario.clock.factor),
    );
    // The scenario's operator plan logs in as the run's operator.
    let mut operator_net = net.clone();
    operator_net.radio_login = logins.as_ref().map(|g| g.operator.clone());
    let mut plan = operator::OperatorPlan::new(&l.scenario.commands, operator_net);
    // `halo fault` talks to this launcher through a socket in the run folder.
    let control_path = out.join("control.sock");
    let _ = std::fs::remove_file(&control_path);
    let control = tokio::net::UnixListener::bind(&control_path)
        .with_context(|| format!("cannot listen on {}", control_path.display()))?;
    let mut last_t_s = 0.0;
    let mut interrupted = false;
    let mut poll = tokio::time::interval(Duration::from_millis(250));
    let ctrl_c = halo_link::shutdown_signal();
    tokio::pin!(ctrl_c);
    loop {
        tokio::select! {
            s = status_sub.recv_async() => {
                if let Ok(s) = s {
                    if let Ok(st) = decode::<SimStatus>(&s.payload().to_bytes()) {
                        let dv: f64 = st.deputies.iter().map(|d| d.delta_v_mps).sum();
                        let live = st.deputies.iter().filter(|d| d.link != halo_proto::sim::DeputyLink::Lost).count();
                        last_t_s = st.t_s;
                        injector.paced(st.t_s, lockstep);
                        let applied = injector.records.len();
                        injector.advance(st.t_s, &mut faults::Procs { dynamics: &mut dynamics, ground: &mut ground, agents: &mut agents }).await;
                        if injector.records.len() > applied {
                            rewrite_processes(out, &procs_head, &dynamics, &ground, &agents);
                        }
                        plan.advance(st.t_s);
                        bar.set_position(st.t_s as u64);
                        bar.set_message(format!("coverage {:.1}%  Δv {:.2} m/s  deputies {live}/{}  collisions {}", 100.0 * st.coverage_fraction, dv, st.deputies.len(), st.collisions));
                    }
                }
            }
            _ = poll.tick() => {
                // The mission ends with the dynamics server, unless it is
                // down for a planned restart.
                if dynamics.poll() && !injector.restarting(&halo_world::scenario::faults::FaultTarget::Dynamics) {
                    break;
                }
                // Wall-clock deadlines (a paused dynamics server sends no progress).
                injector.advance(last_t_s, &mut faults::Procs { dynamics: &mut dynamics, ground: &mut ground, agents: &mut agents }).await;
                for a in agents.iter_mut() {
                    if a.outcome == Outcome::Running && a.poll() && a.outcome.failed() && !a.planned_exit {
                        bar.println(format!("warning: {} exited early: {:?} (log: {})", a.name(), a.outcome, a.log.display()));
                    }
                }
            }
            c = control.accept() => {
                if let Ok((stream, _)) = c {
                    let answer = control_request(stream, &mut injector).await;
                    injector.advance(last_t_s, &mut faults::Procs { dynamics: &mut dynamics, ground: &mut ground, agents: &mut agents }).await;
                    if let Some((mut w, text)) = answer {
                        use tokio::io::AsyncWriteExt;
                        let _ = w.write_all(text.as_bytes()).await;
                    }
                    rewrite_processes(out, &procs_head, &dynamics, &ground, &agents);
                }
            }
            _ = &mut ctrl_c, if !interrupted => {
                interrupted = true;
                bar.println("stopping: asking the dynamics server to end the mission (Ctrl-C again is ignored; wait)");
                dynamics.terminate();
            }
        }
    }
    bar.finish_and_clear();
    drop(control);
    let _ = std::fs::remove_file(&control_path);
    // A paused process must run again to be stopped in order.
    injector
        .lift_all(
            last_t_s,
            &mut faults::Procs {
                dynamics: &mut dynamics,
                ground: &mut ground,
                agents: &mut agents,
            },
        )
        .await;
    // Outcomes of commands still in flight (while the station still runs).
    let commands = plan.finish().await;
    drop(status_sub);
    let _ = observer.close().await;
    let dyn_outcome = dynamics.wait().await;

    // Agents leave on the end announcement; stop stragglers.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    for a in agents.iter_mut() {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        if tokio::time::timeout(left, a.wait()).await.is_err() {
            a.stop(Duration::from_secs(2)).await;
        }
    }
    ground.stop(Duration::from_secs(5)).await;

    let world_path = out.join("world.json");
    let world: WorldReport = std::fs::read_to_string(&world_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .with_context(|| {
            format!(
                "the dynamics server ({dyn_outcome:?}) left no readable {}:\n{}",
                world_path.display(),
                dynamics.log_tail(20)
            )
        })?;
    let processes = records(&dynamics, &ground, &agents);
    let hard_violations = world.breaches.hard();
    let ok = processes
        .iter()
        .all(|p| !p.outcome.failed() || p.planned_exit)
        && hard_violations == 0;
    let mut rta = Vec::new();
    let mut rta_missing = Vec::new();
    let mut rta_violations: BTreeMap<String, u64> = BTreeMap::new();
    let mut links = Vec::new();
    for a in &world.agents {
        let path = out.join(format!("agent-{}.json", a.id));
        let (stats, ground_parks) = match std::fs::read_to_string(&path) {
            Ok(t) => {
                let r: halo_agent::AgentRecord = serde_json::from_str(&t)
                    .with_context(|| format!("{} is not a deputy's record", path.display()))?;
                links.extend(r.links);
                (r.rta, r.ground_parks)
            }
            // A deputy that was killed writes no record.
            Err(_) => {
                rta_missing.push(a.id);
                continue;
            }
        };
        for (k, n) in &stats.violations {
            *rta_violations.entry(k.clone()).or_default() += n;
        }
        rta.push(AgentRta {
            id: a.id,
            stats,
            ground_parks,
        });
    }
    // The station's view of the ground links (a station that was killed
    // wrote none).
    #[derive(serde::Deserialize)]
    struct GroundLinks {
        links: Vec<halo_proto::health::LinkRecord>,
    }
    if let Some(g) = std::fs::read_to_string(out.join("ground.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<GroundLinks>(&t).ok())
    {
        links.extend(g.links);
    }
    let summary = Summary {
        seed: world.seed,
        clock: world.clock,
        model: world.model,
        tumble: world.tumble,
        task: l.scenario.mission.task.as_str().to_string(),
        controller: match l.scenario.agents.controller {
            halo_proto::ControllerKind::Nncs => {
                format!("nncs (policy {})", l.scenario.agents.policy)
            }
            c => c.to_string(),
        },
        end_reason: world.end_reason,
        sim_time_s: world.sim_time_s,
        steps: world.steps,
        wall_time_s: started.elapsed().as_secs_f64(),
        coverage_fraction: world.coverage_fraction,
        collisions: world.collisions,
        agents: world.agents,
        events: world.events,
        timing: world.timing,
        plant_bus: world.plant_bus,
        rta_set: l.scenario.rta.set.clone(),
        violations: world.breaches,
        hard_violations,
        rta_violations,
        rta,
        rta_missing,
        links,
        faults: injector.records,
        commands,
        processes,
        ok,
    };
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(summary)
}
