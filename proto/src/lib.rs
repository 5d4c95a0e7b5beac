//! # halo wire protocol
//!
//! Every message that crosses a process boundary is defined here, one module
//! per direction of traffic, so the file list shows who talks to whom:
//!
//! | module        | direction                          | network     |
//! |---------------|------------------------------------|-------------|
//! | [`sensors`]   | dynamics server → one deputy       | plant bus   |
//! | [`actuator`]  | one deputy → dynamics server       | plant bus   |
//! | [`sim`]       | dynamics server → launcher/observers | plant bus (simulation harness) |
//! | [`telemetry`] | deputy → ground                    | radio       |
//! | [`command`]   | ground station ↔ deputy (commands, outcomes; what a command asks is [`body`]) | radio |
//! | [`operator`]  | operator CLI ↔ ground station      | radio       |
//! | [`fleet`]     | deputy ↔ deputy                    | radio       |
//! | [`journal`]   | deputy → ground (a flight-software journal, in a command's answer) | radio |
//!
//! [`keys`] builds and parses every zenoh key expression and [`wire`]
//! frames each message with a magic, a protocol version and a kind byte.
//! This crate is types only (serde, bincode, thiserror, and HMAC-SHA256 for
//! the plant bus's origin tags in [`actuator`]): the zenoh sessions
//! that carry them are the `halo-link` crate's, used by the process crates.
//!
//! The **plant bus** stands for the wiring inside one satellite (its own
//! sensors and actuators); the **radio network** is the link between
//! spacecraft and to the ground, which may fail. They are separate zenoh
//! networks with separate routers, so cutting the radio can never cut a
//! deputy off from its own sensors.

pub mod actuator;
pub mod body;
pub mod command;
pub mod downlink;
pub mod fleet;
pub mod health;
pub mod journal;
pub mod keys;
pub mod operator;
pub mod sensors;
pub mod sim;
pub mod telemetry;
pub mod wire;

pub use keys::{DeputyId, Keys};
pub use wire::{decode, encode, DecodeError, Message, PROTOCOL_VERSION};

/// Which primary controller a deputy flies with. On the wire because the
/// ground can switch it and telemetry reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Classical waypoint guidance: CW two-impulse hops between viewpoints.
    Baseline,
    /// Free drift: zero thrust and zero torque.
    None,
    /// Deliberately unsafe: full thrust toward the chief or the nearest deputy.
    Adversarial,
    // New variants go last: the wire encoding is the variant index.
    /// A learned policy set: Q-network viewpoint planner + neural-network
    /// controller (the policy named by `agents.policy`).
    Nncs,
    /// Passive natural-motion circumnavigation: one trim onto a closed
    /// relative orbit, then coast.
    Nmt,
}

impl ControllerKind {
    /// Every controller, in declaration order (the wire order).
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::Baseline,
        ControllerKind::None,
        ControllerKind::Adversarial,
        ControllerKind::Nncs,
        ControllerKind::Nmt,
    ];

    /// One line on what the controller does (for command-line help).
    pub fn help(self) -> &'static str {
        match self {
            ControllerKind::Baseline => {
                "Classical waypoint guidance: CW two-impulse hops between viewpoints"
            }
            ControllerKind::None => "Free drift: zero thrust and zero torque",
            ControllerKind::Adversarial => {
                "Deliberately unsafe: full thrust toward the chief or the nearest deputy"
            }
            ControllerKind::Nncs => {
                "A learned policy set: Q-network viewpoint planner + neural-network controller (the policy named by `agents.policy`)"
            }
            ControllerKind::Nmt => {
                "Passive natural-motion circumnavigation: one trim onto a closed relative orbit, then coast"
            }
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            ControllerKind::Baseline => "baseline",
            ControllerKind::Nncs => "nncs",
            ControllerKind::Nmt => "nmt",
            ControllerKind::None => "none",
            ControllerKind::Adversarial => "adversarial",
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "baseline" => Ok(Self::Baseline),
            "nncs" => Ok(Self::Nncs),
            "nmt" => Ok(Self::Nmt),
            "none" => Ok(Self::None),
            "adversarial" => Ok(Self::Adversarial),
            other => Err(format!(
                "unknown controller {other:?}; expected one of baseline, nncs, nmt, none, adversarial"
            )),
        }
    }
}

/// What the operator flies instead of the deputy's primary.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OverrideCommand {
    /// Keep the position of the moment the override starts.
    Hold,
    /// The RTA's passively safe parking orbit.
    Park,
    /// Retreat radially from the chief (to 200 m, or stay if farther) and hold.
    Abort,
    /// Fly to this point of Hill's frame (m) and hold it.
    Goto { r_hill_m: [f64; 3] },
    /// Deliver this Δv (Hill's frame, m/s), then coast.
    Burn { dv_hill_mps: [f64; 3] },
}

impl std::fmt::Display for OverrideCommand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OverrideCommand::Hold => f.write_str("hold"),
            OverrideCommand::Park => f.write_str("park"),
            OverrideCommand::Abort => f.write_str("abort"),
            OverrideCommand::Goto { r_hill_m: r } => write!(f, "goto {} {} {}", r[0], r[1], r[2]),
            OverrideCommand::Burn { dv_hill_mps: d } => {
                write!(f, "burn {} {} {}", d[0], d[1], d[2])
            }
        }
    }
}
