//! The ground station process.

use halo_proto::keys::Topic;
use halo_proto::link::{self, LinkError, NetArgs, Role};
use halo_proto::telemetry::{RtaEvent, Telemetry};
use halo_proto::{decode, DeputyId, Keys, MalformedCounter};
use serde::Serialize;
use std::collections::BTreeMap;
use std::future::Future;
use std::io::Write;
use std::path::Path;
use std::time::Duration;
use zenoh::sample::SampleKind;

#[derive(Debug, thiserror::Error)]
pub enum GroundError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Keys(#[from] halo_proto::keys::KeyError),
    #[error("cannot write {path}: {reason}")]
    Write { path: String, reason: String },
}

#[derive(Debug, Clone, Serialize)]
pub struct RadioEvent {
    /// Telemetry time of the last message heard before the event, if any.
    pub last_t_s: Option<f64>,
    pub up: bool,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct DeputyDigest {
    pub id: u32,
    pub telemetry_messages: u64,
    pub last: Option<Telemetry>,
    pub radio_events: Vec<RadioEvent>,
    /// The RTA timeline: when and why the filter stepped in (and out).
    pub rta_timeline: Vec<TimelineEntry>,
}

#[derive(Debug, Clone, Serialize)]
pub struct TimelineEntry {
    pub t_s: f64,
    pub intervened: bool,
    pub because_of: Vec<String>,
    pub fallback: Option<String>,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct GroundReport {
    pub deputies: Vec<DeputyDigest>,
    pub malformed_messages: u64,
}

fn write_err(path: &Path, e: impl std::fmt::Display) -> GroundError {
    GroundError::Write {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Serve as the radio router and telemetry sink until `shutdown` resolves.
pub async fn run(
    net: &NetArgs,
    out: Option<&Path>,
    shutdown: impl Future<Output = ()>,
) -> Result<GroundReport, GroundError> {
    let keys = Keys::new(&net.mission)?;
    let session = link::open("radio", Role::Router, &net.radio, net, Duration::ZERO).await?;
    tracing::info!(endpoint = %net.radio, mission = %net.mission, "radio router up");
    let tel_sub = session
        .declare_subscriber(keys.telemetry_all())
        .await
        .map_err(|e| LinkError::zenoh("declare telemetry subscriber", e))?;
    let live_sub = session
        .liveliness()
        .declare_subscriber(keys.radio_alive_all())
        .history(true)
        .await
        .map_err(|e| LinkError::zenoh("declare liveliness subscriber", e))?;
    let rta_sub = session
        .declare_subscriber(keys.rta_all())
        .await
        .map_err(|e| LinkError::zenoh("declare rta subscriber", e))?;
    let mut rta_log = match out {
        Some(dir) => {
            let path = dir.join("rta.jsonl");
            Some(std::io::BufWriter::new(
                std::fs::File::create(&path).map_err(|e| write_err(&path, e))?,
            ))
        }
        None => None,
    };
    let mut log = match out {
        Some(dir) => {
            let path = dir.join("telemetry.jsonl");
            Some(std::io::BufWriter::new(
                std::fs::File::create(&path).map_err(|e| write_err(&path, e))?,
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
            s = tel_sub.recv_async() => {
                let Ok(s) = s else { break };
                let key = s.key_expr().as_str().to_string();
                let t = match decode::<Telemetry>(&s.payload().to_bytes()) {
                    Ok(t) => t,
                    Err(e) => { malformed.record(&key, &e); continue; }
                };
                if keys.parse(&key) != Ok(Topic::Telemetry(t.deputy)) {
                    tracing::warn!(key, deputy = %t.deputy, "telemetry on another deputy's key; dropped");
                    continue;
                }
                if let Some(w) = log.as_mut() {
                    if let Ok(line) = serde_json::to_string(&t) {
                        let _ = writeln!(w, "{line}");
                    }
                }
                let d = fleet.entry(t.deputy).or_insert_with(|| DeputyDigest { id: t.deputy.0, ..Default::default() });
                d.telemetry_messages += 1;
                tracing::debug!(deputy = %t.deputy, t_s = t.t_s, coverage = t.coverage_known, "telemetry");
                d.last = Some(t);
            }
            s = rta_sub.recv_async() => {
                let Ok(s) = s else { break };
                let key = s.key_expr().as_str().to_string();
                let ev = match decode::<RtaEvent>(&s.payload().to_bytes()) {
                    Ok(e) => e,
                    Err(e) => { malformed.record(&key, &e); continue; }
                };
                if keys.parse(&key) != Ok(Topic::Rta(ev.deputy)) {
                    tracing::warn!(key, deputy = %ev.deputy, "RTA event on another deputy's key; dropped");
                    continue;
                }
                if let Some(w) = rta_log.as_mut() {
                    if let Ok(line) = serde_json::to_string(&ev) {
                        let _ = writeln!(w, "{line}");
                    }
                }
                let because: Vec<String> = ev.binding.iter().map(|b| b.name.clone()).collect();
                if ev.intervened {
                    tracing::info!(deputy = %ev.deputy, t_s = ev.t_s, because_of = ?because, fallback = ?ev.fallback, "RTA intervened");
                }
                let d = fleet.entry(ev.deputy).or_insert_with(|| DeputyDigest { id: ev.deputy.0, ..Default::default() });
                d.rta_timeline.push(TimelineEntry { t_s: ev.t_s, intervened: ev.intervened, because_of: because, fallback: ev.fallback });
            }
            s = live_sub.recv_async() => {
                let Ok(s) = s else { break };
                if let Ok(Topic::RadioAlive(id)) = keys.parse(s.key_expr().as_str()) {
                    let up = s.kind() == SampleKind::Put;
                    let d = fleet.entry(id).or_insert_with(|| DeputyDigest { id: id.0, ..Default::default() });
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
    let report = GroundReport {
        deputies: fleet.into_values().collect(),
        malformed_messages: malformed.count(),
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
    drop((tel_sub, live_sub, rta_sub));
    let _ = session.close().await;
    Ok(report)
}
