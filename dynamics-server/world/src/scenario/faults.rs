//! The scenario's fault plan (`[[faults]]`): which link or process fails,
//! when (mission time), for how long, and how. `halo up` injects it on the
//! real links and processes; `halo fault` adds one to a running mission.

use serde::{Deserialize, Serialize};
use std::fmt;

/// How a link or a process fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// Nothing passes either way, the connection stays open (only a
    /// heartbeat or the lease notices).
    BlackHole,
    /// The connection is torn down, and new ones are refused.
    Reset,
    /// Every byte is held `delay_ms` plus a uniform jitter in `[0, jitter_ms]`.
    Delay,
    /// `loss_percent` of the link's packets are dropped at random, each way
    /// (TCP sends them again: the stream stays whole, it only slows). Needs
    /// iptables and root in the mission's network namespace (`halo chaos`).
    Loss,
    /// The link carries at most `rate_kbps` kilobits per second each way
    /// (bytes are paced, none dropped: a thin radio, a backlog builds).
    Bandwidth,
    /// The process is killed (SIGKILL) and stays dead.
    Kill,
    /// The process is paused (SIGSTOP), then resumed (SIGCONT).
    Stop,
    /// The process is killed, then started again with the same arguments (a
    /// dynamics server resumes its world from the mission journal).
    Restart,
}

impl FaultKind {
    pub fn on_links(self) -> bool {
        matches!(
            self,
            FaultKind::BlackHole
                | FaultKind::Reset
                | FaultKind::Delay
                | FaultKind::Loss
                | FaultKind::Bandwidth
        )
    }

    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::BlackHole => "black-hole",
            FaultKind::Reset => "reset",
            FaultKind::Delay => "delay",
            FaultKind::Loss => "loss",
            FaultKind::Bandwidth => "bandwidth",
            FaultKind::Kill => "kill",
            FaultKind::Stop => "stop",
            FaultKind::Restart => "restart",
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for FaultKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "black-hole" => FaultKind::BlackHole,
            "reset" => FaultKind::Reset,
            "delay" => FaultKind::Delay,
            "loss" => FaultKind::Loss,
            "bandwidth" => FaultKind::Bandwidth,
            "kill" => FaultKind::Kill,
            "stop" => FaultKind::Stop,
            "restart" => FaultKind::Restart,
            o => {
                return Err(format!(
                    "unknown fault kind {o:?}: black-hole, reset, delay, loss, bandwidth (links); kill, stop, restart (processes)"
                ))
            }
        })
    }
}

/// What fails.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FaultTarget {
    /// Deputy `k`'s ground link (`ground:K`).
    GroundLink(u32),
    /// The crosslink between two deputies (`crosslink:J-K`, J < K).
    Crosslink(u32, u32),
    /// Every link between two sets of nodes (`partition:1,2/3,ground`):
    /// the fleet split in two.
    Partition(Vec<String>, Vec<String>),
    /// A deputy's process (`deputy:K`).
    Deputy(u32),
    /// The ground station's process (`ground`).
    Ground,
    /// The dynamics server's process (`dynamics`).
    Dynamics,
}

impl FaultTarget {
    pub fn is_link(&self) -> bool {
        matches!(
            self,
            FaultTarget::GroundLink(_) | FaultTarget::Crosslink(..) | FaultTarget::Partition(..)
        )
    }
}

impl fmt::Display for FaultTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultTarget::GroundLink(k) => write!(f, "ground:{k}"),
            FaultTarget::Crosslink(j, k) => write!(f, "crosslink:{j}-{k}"),
            FaultTarget::Partition(a, b) => write!(f, "partition:{}/{}", a.join(","), b.join(",")),
            FaultTarget::Deputy(k) => write!(f, "deputy:{k}"),
            FaultTarget::Ground => f.write_str("ground"),
            FaultTarget::Dynamics => f.write_str("dynamics"),
        }
    }
}

impl std::str::FromStr for FaultTarget {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let id = |t: &str| -> Result<u32, String> {
            t.trim()
                .parse::<u32>()
                .ok()
                .filter(|&k| k >= 1)
                .ok_or_else(|| format!("{t:?} in {s:?} is not a deputy id (≥ 1)"))
        };
        let node = |t: &str| -> Result<String, String> {
            let t = t.trim();
            if t == "ground" {
                Ok(t.to_string())
            } else {
                id(t).map(|k| k.to_string())
            }
        };
        match s.split_once(':') {
            None if s == "ground" => Ok(FaultTarget::Ground),
            None if s == "dynamics" => Ok(FaultTarget::Dynamics),
            Some(("ground", k)) => Ok(FaultTarget::GroundLink(id(k)?)),
            Some(("deputy", k)) => Ok(FaultTarget::Deputy(id(k)?)),
            Some(("crosslink", jk)) => {
                let (j, k) = jk
                    .split_once('-')
                    .ok_or_else(|| format!("{s:?}: a crosslink is crosslink:J-K"))?;
                let (j, k) = (id(j)?, id(k)?);
                if j == k {
                    return Err(format!("{s:?}: a crosslink joins two different deputies"));
                }
                Ok(FaultTarget::Crosslink(j.min(k), j.max(k)))
            }
            Some(("partition", sides)) => {
                let (a, b) = sides
                    .split_once('/')
                    .ok_or_else(|| format!("{s:?}: a partition is partition:A,B/C,ground"))?;
                let side = |x: &str| -> Result<Vec<String>, String> {
                    let v: Vec<String> = x.split(',').map(node).collect::<Result<_, _>>()?;
                    if v.is_empty() {
                        return Err(format!("{s:?}: an empty side"));
                    }
                    Ok(v)
                };
                let (a, b) = (side(a)?, side(b)?);
                if a.iter().any(|n| b.contains(n)) {
                    return Err(format!("{s:?}: a node on both sides"));
                }
                Ok(FaultTarget::Partition(a, b))
            }
            _ => Err(format!(
                "unknown fault target {s:?}: ground:K, crosslink:J-K, partition:A,B/C,ground (links); deputy:K, ground, dynamics (processes)"
            )),
        }
    }
}

impl Serialize for FaultTarget {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for FaultTarget {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// One planned fault.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    pub target: FaultTarget,
    pub kind: FaultKind,
    /// Mission time it starts, s (applied at the first progress report at
    /// or after it: every `mission.status_period_s`).
    pub at_s: f64,
    /// How long it lasts, mission s; 0: to the end of the mission (a kill
    /// is for good; a restart starts the process again after it).
    #[serde(default)]
    pub for_s: f64,
    /// `delay`: held this long, ms.
    #[serde(default)]
    pub delay_ms: f64,
    /// `delay`: plus up to this much more, ms (uniform).
    #[serde(default)]
    pub jitter_ms: f64,
    /// `loss`: the share of packets dropped, percent, (0, 100).
    #[serde(default)]
    pub loss_percent: f64,
    /// `bandwidth`: kilobits per second each way, [1, 1e6].
    #[serde(default)]
    pub rate_kbps: f64,
}

impl Fault {
    /// Does the target exist in a fleet of `n` deputies?
    pub fn check_fleet(&self, n: u32) -> Result<(), String> {
        let ids: Vec<u32> = match &self.target {
            FaultTarget::GroundLink(k) | FaultTarget::Deputy(k) => vec![*k],
            FaultTarget::Crosslink(j, k) => vec![*j, *k],
            FaultTarget::Partition(a, b) => {
                a.iter().chain(b).filter_map(|x| x.parse().ok()).collect()
            }
            FaultTarget::Ground | FaultTarget::Dynamics => Vec::new(),
        };
        match ids.into_iter().find(|&k| k > n) {
            Some(k) => Err(format!(
                "{}: there is no deputy {k} in a fleet of {n}",
                self.target
            )),
            None => Ok(()),
        }
    }

    /// Is this fault well-formed (kind fits target, times and delays sane)?
    pub fn check(&self) -> Result<(), String> {
        if self.kind.on_links() != self.target.is_link() {
            return Err(format!(
                "a {} fault needs a {} target, not {}",
                self.kind,
                if self.kind.on_links() {
                    "link"
                } else {
                    "process"
                },
                self.target
            ));
        }
        if !(self.at_s.is_finite() && (0.0..=1e9).contains(&self.at_s)) {
            return Err(format!("at_s = {} must be in [0, 1e9]", self.at_s));
        }
        if !(self.for_s.is_finite() && (0.0..=1e9).contains(&self.for_s)) {
            return Err(format!("for_s = {} must be in [0, 1e9]", self.for_s));
        }
        for (name, v) in [("delay_ms", self.delay_ms), ("jitter_ms", self.jitter_ms)] {
            if !(v.is_finite() && (0.0..=600_000.0).contains(&v)) {
                return Err(format!("{name} = {v} must be in [0, 600000]"));
            }
        }
        if self.kind == FaultKind::Loss && !(self.loss_percent > 0.0 && self.loss_percent < 100.0) {
            return Err(format!(
                "loss_percent = {} must be in (0, 100)",
                self.loss_percent
            ));
        }
        if self.kind == FaultKind::Bandwidth && !(1.0..=1e6).contains(&self.rate_kbps) {
            return Err(format!(
                "rate_kbps = {} must be in [1, 1000000]",
                self.rate_kbps
            ));
        }
        if self.kind == FaultKind::Delay && self.delay_ms + self.jitter_ms <= 0.0 {
            return Err("a delay fault needs delay_ms or jitter_ms > 0".to_string());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_print_and_refuse_nonsense() {
        for s in [
            "ground:2",
            "crosslink:1-3",
            "partition:1,2/3,ground",
            "deputy:1",
            "ground",
            "dynamics",
        ] {
            let t: FaultTarget = s.parse().unwrap();
            assert_eq!(t.to_string(), s);
        }
        assert_eq!(
            "crosslink:3-1".parse::<FaultTarget>().unwrap(),
            FaultTarget::Crosslink(1, 3)
        );
        for bad in [
            "ground:0",
            "crosslink:2-2",
            "crosslink:1",
            "partition:1/1",
            "partition:1,",
            "moon",
            "deputy:x",
        ] {
            assert!(bad.parse::<FaultTarget>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_fault_s_kind_must_fit_its_target() {
        let f = |target: &str, kind, delay_ms| Fault {
            target: target.parse().unwrap(),
            kind,
            at_s: 10.0,
            for_s: 5.0,
            delay_ms,
            jitter_ms: 0.0,
            loss_percent: 0.0,
            rate_kbps: 0.0,
        };
        assert!(f("ground:1", FaultKind::BlackHole, 0.0).check().is_ok());
        assert!(f("deputy:1", FaultKind::Stop, 0.0).check().is_ok());
        assert!(f("ground:1", FaultKind::Kill, 0.0).check().is_err());
        assert!(f("deputy:1", FaultKind::Reset, 0.0).check().is_err());
        // The restarted server resumes the world from its journal.
        assert!(f("dynamics", FaultKind::Restart, 0.0).check().is_ok());
        assert!(
            f("ground:1", FaultKind::Delay, 0.0).check().is_err(),
            "a delay of nothing"
        );
        assert!(f("ground:1", FaultKind::Delay, 250.0).check().is_ok());
        let mut loss = f("crosslink:1-2", FaultKind::Loss, 0.0);
        assert!(loss.check().is_err(), "a loss of nothing");
        loss.loss_percent = 20.0;
        assert!(loss.check().is_ok());
        let mut thin = f("ground:2", FaultKind::Bandwidth, 0.0);
        assert!(thin.check().unwrap_err().contains("rate_kbps"));
        thin.rate_kbps = 16.0;
        assert!(thin.check().is_ok());
    }
}
