//! What a ground command asks a deputy to do ([`CommandBody`]), in the
//! words of `halo ground` too. Carried by [`crate::command::Command`] and
//! journalled by the flight software ([`crate::journal`]).

use crate::ControllerKind;
pub use crate::OverrideCommand;
use serde::{Deserialize, Serialize};
use std::fmt;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandBody {
    /// Switch the primary controller.
    SetController(ControllerKind),
    /// Turn an RTA constraint on or off (hard constraints refuse to turn off).
    RtaSetEnabled { constraint: String, enabled: bool },
    /// Set an RTA constraint parameter (validated against its range).
    RtaSetParam {
        constraint: String,
        param: String,
        value: f64,
    },
    /// Reorder the soft RTA constraints, highest priority (relaxed last) first.
    RtaSetPriority { order: Vec<String> },
    /// Change nothing; answer with the RTA configuration ([`RtaReport`]).
    RtaShow,
    /// Change nothing; answer with the deputy's state now ([`Snapshot`]):
    /// how a (restarted or reconnected) station rebuilds its fleet state.
    Snapshot,
    /// Fly a learned policy set (a folder of the deputy's models, by name):
    /// the deputy loads and checks it, or refuses and keeps what it flies.
    SetPolicy { name: String },
    /// Fly the operator's override instead of the deputy's own primary,
    /// through the RTA, until [`CommandBody::Release`].
    Override(OverrideCommand),
    /// End the override: the deputy's own primary flies again, planning
    /// afresh from where it is.
    Release,
    /// Change nothing; answer with the flight software's journal
    /// ([`crate::journal::FswJournal`]): what `halo ground coa` seeds its
    /// predictions from.
    Journal,
    /// A manual plan, flown as an override: `goto` each waypoint (Hill's
    /// frame, m) in turn, the next once within `arrive_m` of this one and
    /// nearly stopped; the last is held until `release`.
    FlyPlan {
        waypoints: Vec<[f64; 3]>,
        arrive_m: f64,
    },
}

/// A command in the words of `halo ground`: `rta set speed_limit v0_mps
/// 0.3`, `controller nncs`, `snapshot`.
impl fmt::Display for CommandBody {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CommandBody::SetController(k) => write!(f, "controller {k}"),
            CommandBody::RtaSetEnabled {
                constraint,
                enabled,
            } => write!(
                f,
                "rta {} {constraint}",
                if *enabled { "enable" } else { "disable" }
            ),
            CommandBody::RtaSetParam {
                constraint,
                param,
                value,
            } => write!(f, "rta set {constraint} {param} {value}"),
            CommandBody::RtaSetPriority { order } => write!(f, "rta priority {}", order.join(" ")),
            CommandBody::RtaShow => f.write_str("rta show"),
            CommandBody::Snapshot => f.write_str("snapshot"),
            CommandBody::SetPolicy { name } => write!(f, "policy set {name}"),
            CommandBody::Override(o) => write!(f, "override {o}"),
            CommandBody::Release => f.write_str("release"),
            CommandBody::Journal => f.write_str("journal"),
            CommandBody::FlyPlan {
                waypoints,
                arrive_m,
            } => {
                write!(f, "plan arrive={arrive_m}")?;
                for w in waypoints {
                    write!(f, " {},{},{}", w[0], w[1], w[2])?;
                }
                Ok(())
            }
        }
    }
}

/// A command from the words of `halo ground` (what [`fmt::Display`]
/// prints): `rta set speed_limit v0_mps 0.3`, `rta disable sun_keep_out`,
/// `rta priority a b c`, `rta show`, `controller baseline`, `policy set
/// fuel-saver`, `override hold|park|abort`, `override goto X Y Z`,
/// `override burn DX DY DZ`, `release`, `snapshot`.
impl std::str::FromStr for CommandBody {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let w: Vec<&str> = s.split_whitespace().collect();
        let num = |x: &str| -> Result<f64, String> {
            x.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{x:?} is not a finite number"))
        };
        let three = |rest: &[&str], what: &str| -> Result<[f64; 3], String> {
            match rest {
                [a, b, c] => Ok([num(a)?, num(b)?, num(c)?]),
                _ => Err(format!("`override {what}` takes three numbers")),
            }
        };
        Ok(match w.as_slice() {
            ["rta", "show"] => CommandBody::RtaShow,
            ["rta", "enable", c] => CommandBody::RtaSetEnabled {
                constraint: c.to_string(),
                enabled: true,
            },
            ["rta", "disable", c] => CommandBody::RtaSetEnabled {
                constraint: c.to_string(),
                enabled: false,
            },
            ["rta", "set", c, p, v] => CommandBody::RtaSetParam {
                constraint: c.to_string(),
                param: p.to_string(),
                value: num(v)?,
            },
            ["rta", "priority", order @ ..] if !order.is_empty() => CommandBody::RtaSetPriority {
                order: order.iter().map(|c| c.to_string()).collect(),
            },
            ["controller", k] => CommandBody::SetController(k.parse()?),
            ["policy", "set", name] => match name.parse::<ControllerKind>() {
                Ok(k) if k != ControllerKind::Nncs => CommandBody::SetController(k),
                _ => CommandBody::SetPolicy {
                    name: name.to_string(),
                },
            },
            ["override", "hold"] => CommandBody::Override(OverrideCommand::Hold),
            ["override", "park"] => CommandBody::Override(OverrideCommand::Park),
            ["override", "abort"] => CommandBody::Override(OverrideCommand::Abort),
            ["override", "goto", rest @ ..] => CommandBody::Override(OverrideCommand::Goto {
                r_hill_m: three(rest, "goto")?,
            }),
            ["override", "burn", rest @ ..] => CommandBody::Override(OverrideCommand::Burn {
                dv_hill_mps: three(rest, "burn")?,
            }),
            ["release"] => CommandBody::Release,
            ["snapshot"] => CommandBody::Snapshot,
            ["journal"] => CommandBody::Journal,
            ["plan", rest @ ..] => {
                let mut arrive_m = 2.0;
                let mut waypoints = Vec::new();
                for w in rest {
                    if let Some(a) = w.strip_prefix("arrive=") {
                        arrive_m = num(a)?;
                        continue;
                    }
                    let xyz = w.split(',').map(num).collect::<Result<Vec<f64>, String>>()?;
                    let [x, y, z] = xyz[..] else {
                        return Err(format!("plan: {w:?} is not a waypoint X,Y,Z (m)"));
                    };
                    waypoints.push([x, y, z]);
                }
                if waypoints.is_empty() {
                    return Err("plan: give at least one waypoint X,Y,Z (m)".into());
                }
                CommandBody::FlyPlan { waypoints, arrive_m }
            }
            _ => {
                return Err(format!(
                    "not a command: {s:?} (one of: rta show | rta enable C | rta disable C | rta set C PARAM VALUE | \
                     rta priority C… | controller NAME | policy set NAME | override hold|park|abort | \
                     override goto X Y Z | override burn DX DY DZ | release)"
                ))
            }
        })
    }
}

impl CommandBody {
    /// A query changes nothing: it is answered afresh each time it comes.
    pub fn is_query(&self) -> bool {
        matches!(
            self,
            CommandBody::RtaShow | CommandBody::Snapshot | CommandBody::Journal
        )
    }
}
