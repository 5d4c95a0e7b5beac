//! Fault injection on a launched mission: a relay on every radio link
//! (`halo_link::proxy`, so a link can be black-holed, reset or slowed
//! without privileges), the scenario's fault plan applied on mission time,
//! faults from `halo fault` applied at once, and a record of each.
//!
//! ```text
//!   deputy k ──► relay ground:k ──► ground station        (one per deputy)
//!   deputy k ──► relay crosslink:j-k ──► deputy j          (one per pair, j < k)
//! ```

use super::children::Child;
use anyhow::Context;
use halo_link::proxy::{FaultProxy, LinkFault};
use halo_world::scenario::faults::{Fault, FaultKind, FaultTarget};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::Duration;

/// The relays of every radio link of a mission.
pub struct Relays {
    ground: BTreeMap<u32, FaultProxy>,
    cross: BTreeMap<(u32, u32), FaultProxy>,
}

fn loopback(port: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], port))
}

impl Relays {
    /// A relay to the ground station (`radio_port`) for each of `n`
    /// deputies, and one per pair to the lower-numbered deputy's crosslink.
    pub async fn start(n: u32, radio_port: u16, crosslink_ports: &[u16]) -> anyhow::Result<Self> {
        let any = loopback(0);
        let mut ground = BTreeMap::new();
        let mut cross = BTreeMap::new();
        for k in 1..=n {
            ground.insert(
                k,
                FaultProxy::start(any, loopback(radio_port))
                    .await
                    .context("cannot start a ground-link relay")?,
            );
            for j in 1..k {
                let up = loopback(crosslink_ports[j as usize - 1]);
                cross.insert(
                    (j, k),
                    FaultProxy::start(any, up)
                        .await
                        .context("cannot start a crosslink relay")?,
                );
            }
        }
        Ok(Self { ground, cross })
    }

    /// The ground endpoint deputy `k` connects to.
    pub fn radio_for(&self, k: u32) -> Option<String> {
        self.ground.get(&k).map(FaultProxy::endpoint)
    }

    /// The crosslink endpoints deputy `k` connects to (its lower neighbours').
    pub fn peers_for(&self, k: u32) -> Vec<String> {
        (1..k)
            .filter_map(|j| self.cross.get(&(j, k)).map(FaultProxy::endpoint))
            .collect()
    }

    /// The relays a link target covers (a partition: every link across it).
    fn of(&self, t: &FaultTarget) -> Vec<&FaultProxy> {
        match t {
            FaultTarget::GroundLink(k) => self.ground.get(k).into_iter().collect(),
            FaultTarget::Crosslink(j, k) => self.cross.get(&(*j, *k)).into_iter().collect(),
            FaultTarget::Partition(a, b) => {
                let across = |x: &str, y: &str| {
                    (a.iter().any(|n| n == x) && b.iter().any(|n| n == y))
                        || (a.iter().any(|n| n == y) && b.iter().any(|n| n == x))
                };
                let ground = self
                    .ground
                    .iter()
                    .filter(|(k, _)| across("ground", &k.to_string()))
                    .map(|(_, p)| p);
                let cross = self
                    .cross
                    .iter()
                    .filter(|((j, k), _)| across(&j.to_string(), &k.to_string()))
                    .map(|(_, p)| p);
                ground.chain(cross).collect()
            }
            _ => Vec::new(),
        }
    }
}

/// Where a fault came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// The scenario's `[[faults]]`, applied on mission time.
    Plan,
    /// `halo fault`, applied at once.
    Operator,
}

/// One fault as it was injected (`summary.json` → `faults`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FaultRecord {
    pub target: FaultTarget,
    pub kind: FaultKind,
    pub source: Source,
    /// Mission time it was planned for, s.
    pub planned_at_s: f64,
    /// Mission time and Unix time it was applied (s).
    pub started_t_s: f64,
    pub started_unix_s: f64,
    /// When it was lifted (a restart: when the process was started again).
    pub ended_t_s: Option<f64>,
    pub ended_unix_s: Option<f64>,
    /// What could not be done, if anything.
    pub note: Option<String>,
}

use halo_proto::health::unix_now_s as unix_now;

/// The processes a fault may act on.
pub struct Procs<'a> {
    pub dynamics: &'a mut Child,
    pub ground: &'a mut Child,
    pub agents: &'a mut [Child],
}

impl Procs<'_> {
    fn of(&mut self, t: &FaultTarget) -> Option<&mut Child> {
        match t {
            FaultTarget::Dynamics => Some(self.dynamics),
            FaultTarget::Ground => Some(self.ground),
            FaultTarget::Deputy(k) => self.agents.iter_mut().find(|c| c.id == Some(*k)),
            _ => None,
        }
    }
}

/// The plan and what has been done of it.
pub struct Injector {
    relays: Option<Relays>,
    deputies: u32,
    pending: Vec<(Fault, Source)>,
    /// Applied faults that end: the fault, its record, and a wall-clock
    /// deadline (the same duration at the mission's pace): whichever comes
    /// first lifts it, so a fault that stops the mission clock itself (the
    /// dynamics server paused) still ends.
    active: Vec<(Fault, usize, tokio::time::Instant)>,
    /// Wall seconds per mission second (the clock factor's inverse in real
    /// time; measured from the progress reports in lockstep).
    wall_per_mission_s: f64,
    paced_from: Option<(tokio::time::Instant, f64)>,
    pub records: Vec<FaultRecord>,
}

impl Injector {
    pub fn new(
        plan: &[Fault],
        relays: Option<Relays>,
        deputies: u32,
        wall_per_mission_s: Option<f64>,
    ) -> Self {
        // Lockstep: measured as the mission goes (`paced`); until then, a guess.
        let wall_per_mission_s = wall_per_mission_s.unwrap_or(1e-3);
        let mut pending: Vec<(Fault, Source)> =
            plan.iter().map(|f| (f.clone(), Source::Plan)).collect();
        pending.sort_by(|a, b| a.0.at_s.total_cmp(&b.0.at_s));
        Self {
            relays,
            deputies,
            pending,
            active: Vec::new(),
            wall_per_mission_s,
            paced_from: None,
            records: Vec::new(),
        }
    }

    /// Add a fault to apply at the next `advance` (from `halo fault`).
    pub fn inject(&mut self, f: Fault) -> Result<(), String> {
        f.check()?;
        if f.target.is_link() {
            let relays = self.relays.as_ref().ok_or(
                "this mission has no link relays: start it with `halo up --faults` (or a fault plan with a link fault)",
            )?;
            if relays.of(&f.target).is_empty() {
                return Err(format!("no such link in this mission: {}", f.target));
            }
        }
        if let FaultTarget::Deputy(k) = f.target {
            if k > self.deputies {
                return Err(format!(
                    "no such process in this mission: deputy {k} (it has {})",
                    self.deputies
                ));
            }
        }
        self.pending.insert(0, (f, Source::Operator));
        Ok(())
    }

    /// Is `target` down now for a restart still to come?
    pub fn restarting(&self, target: &FaultTarget) -> bool {
        self.active
            .iter()
            .any(|(f, _, _)| f.kind == FaultKind::Restart && &f.target == target)
    }

    /// A progress report at mission time `t_s`: learn the pace (lockstep).
    pub fn paced(&mut self, t_s: f64, lockstep: bool) {
        let now = tokio::time::Instant::now();
        match self.paced_from {
            Some((t0, m0)) if lockstep && t_s > m0 + 1.0 => {
                self.wall_per_mission_s = (now - t0).as_secs_f64() / (t_s - m0);
            }
            None => self.paced_from = Some((now, t_s)),
            _ => {}
        }
    }

    /// Apply what is due at mission time `t_s`, lift what has lasted (in
    /// mission time, or its wall-clock deadline).
    pub async fn advance(&mut self, t_s: f64, procs: &mut Procs<'_>) {
        let mut i = 0;
        while i < self.pending.len() {
            let due = self.pending[i].1 == Source::Operator || self.pending[i].0.at_s <= t_s;
            if !due {
                i += 1;
                continue;
            }
            let (f, source) = self.pending.remove(i);
            let note = self.start(&f, procs).await.err();
            if let Some(n) = &note {
                tracing::warn!(target = %f.target, kind = %f.kind, "fault not applied: {n}");
            } else {
                tracing::info!(target = %f.target, kind = %f.kind, t_s, "fault injected");
            }
            self.records.push(FaultRecord {
                target: f.target.clone(),
                kind: f.kind,
                source,
                planned_at_s: f.at_s,
                started_t_s: t_s,
                started_unix_s: unix_now(),
                ended_t_s: None,
                ended_unix_s: None,
                note: note.clone(),
            });
            let ends = f.for_s > 0.0 || f.kind == FaultKind::Restart;
            if note.is_none() && ends && f.kind != FaultKind::Kill {
                let mut f = f;
                // Operator faults count their duration from now.
                f.at_s = t_s;
                let wall =
                    Duration::from_secs_f64((f.for_s * self.wall_per_mission_s).clamp(0.0, 1e6));
                self.active.push((
                    f,
                    self.records.len() - 1,
                    tokio::time::Instant::now() + wall,
                ));
            }
        }
        let mut k = 0;
        while k < self.active.len() {
            let (f, rec, wall_end) = &self.active[k];
            if f.at_s + f.for_s <= t_s || *wall_end <= tokio::time::Instant::now() {
                let (f, rec) = (f.clone(), *rec);
                self.active.remove(k);
                let note = self.end(&f, procs).await.err();
                tracing::info!(target = %f.target, kind = %f.kind, t_s, "fault lifted");
                let r = &mut self.records[rec];
                r.ended_t_s = Some(t_s);
                r.ended_unix_s = Some(unix_now());
                if note.is_some() {
                    r.note = note;
                }
            } else {
                k += 1;
            }
        }
    }

    async fn start(&mut self, f: &Fault, procs: &mut Procs<'_>) -> Result<(), String> {
        if f.target.is_link() {
            let relays = self
                .relays
                .as_ref()
                .ok_or("no link relays in this mission")?;
            let links = relays.of(&f.target);
            if links.is_empty() {
                return Err(format!("no such link in this mission: {}", f.target));
            }
            let fault = match f.kind {
                FaultKind::BlackHole => LinkFault::BlackHole,
                FaultKind::Reset => LinkFault::Reset,
                FaultKind::Delay => LinkFault::Delay {
                    delay: Duration::from_secs_f64(f.delay_ms / 1000.0),
                    jitter: Duration::from_secs_f64(f.jitter_ms / 1000.0),
                },
                FaultKind::Bandwidth => LinkFault::Throttle {
                    bytes_per_s: f.rate_kbps * 1000.0 / 8.0,
                },
                FaultKind::Loss => {
                    let ports: Vec<u16> = links.iter().map(|p| p.local_addr().port()).collect();
                    return packet_loss(&ports, f.loss_percent, true);
                }
                k => return Err(format!("{k} is not a link fault")),
            };
            links.iter().for_each(|p| p.set(fault));
            return Ok(());
        }
        let child = procs
            .of(&f.target)
            .ok_or_else(|| format!("no such process in this mission: {}", f.target))?;
        if child.poll() {
            return Err(format!("{} is not running", f.target));
        }
        match f.kind {
            FaultKind::Kill | FaultKind::Restart => {
                child.planned_exit = true;
                child.signal(libc::SIGKILL);
                let _ = tokio::time::timeout(Duration::from_secs(5), child.wait()).await;
            }
            FaultKind::Stop => child.signal(libc::SIGSTOP),
            k => return Err(format!("{k} is not a process fault")),
        }
        Ok(())
    }

    async fn end(&mut self, f: &Fault, procs: &mut Procs<'_>) -> Result<(), String> {
        if f.target.is_link() {
            if let Some(r) = self.relays.as_ref() {
                let links = r.of(&f.target);
                if f.kind == FaultKind::Loss {
                    let ports: Vec<u16> = links.iter().map(|p| p.local_addr().port()).collect();
                    return packet_loss(&ports, f.loss_percent, false);
                }
                links.iter().for_each(|p| p.set(LinkFault::None));
            }
            return Ok(());
        }
        let child = procs
            .of(&f.target)
            .ok_or_else(|| format!("no such process: {}", f.target))?;
        match f.kind {
            FaultKind::Stop => {
                child.signal(libc::SIGCONT);
                Ok(())
            }
            FaultKind::Restart => child
                .respawn()
                .map_err(|e| format!("cannot start it again: {e:#}")),
            _ => Ok(()),
        }
    }

    /// Lift everything still active (the mission is ending): a stopped
    /// process is resumed so it can be stopped in order.
    pub async fn lift_all(&mut self, t_s: f64, procs: &mut Procs<'_>) {
        for (f, rec, _) in std::mem::take(&mut self.active) {
            // A restart still pending is not carried out at the end; a loss
            // rule is removed (it lives in the namespace, not the process).
            if f.kind != FaultKind::Stop && !f.target.is_link() {
                continue;
            }
            let _ = self.end(&f, procs).await;
            let r = &mut self.records[rec];
            r.ended_t_s = Some(t_s);
            r.ended_unix_s = Some(unix_now());
        }
    }
}

/// Drop `percent` of the packets to and from each relay port (the deputy's
/// side of the link), or remove that rule again: iptables' `statistic`
/// match, on this network namespace's loopback. TCP sends what is dropped
/// again, so the streams stay whole.
fn packet_loss(ports: &[u16], percent: f64, add: bool) -> Result<(), String> {
    let p = format!("{:.4}", percent / 100.0);
    for port in ports {
        for dir in ["--dport", "--sport"] {
            let port_s = port.to_string();
            let args = [
                if add { "-I" } else { "-D" },
                "INPUT",
                "-p",
                "tcp",
                dir,
                &port_s,
                "-m",
                "statistic",
                "--mode",
                "random",
                "--probability",
                &p,
                "-j",
                "DROP",
            ];
            let out = std::process::Command::new("iptables")
                .args(args)
                .output()
                .map_err(|e| format!("cannot run iptables ({e}): a loss fault needs iptables (apt-get install iptables) and root in the mission's network namespace (halo chaos, as root)"))?;
            if !out.status.success() {
                return Err(format!(
                    "iptables {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&out.stderr).trim()
                ));
            }
        }
    }
    Ok(())
}
