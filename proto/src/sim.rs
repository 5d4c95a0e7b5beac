//! Dynamics server → launcher and observers, on the plant bus: progress of
//! the simulation and the end of the mission. This is simulation harness
//! traffic (a real satellite has no such channel); deputies only use
//! [`SimEnd`] to know they can shut down.

use crate::keys::DeputyId;
use crate::wire::Message;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DeputyLink {
    /// Answered the last tick in time.
    Live,
    /// Missed at least the last tick's deadline.
    Late,
    /// Its process is gone (liveliness token dropped).
    Lost,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeputyProgress {
    pub id: DeputyId,
    pub link: DeputyLink,
    pub delta_v_mps: f64,
    pub points_inspected: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimStatus {
    pub tick: u64,
    pub t_s: f64,
    pub max_time_s: f64,
    pub coverage_fraction: f64,
    pub collisions: u32,
    pub deputies: Vec<DeputyProgress>,
}

impl Message for SimStatus {
    const KIND: u8 = 6;
    const NAME: &'static str = "SimStatus";
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    CoverageReached,
    MaxTime,
    Stopped,
    NoDeputies,
    /// Docking (`mission.task = "docking"`): every deputy's approach is
    /// over (docked, crashed at the port, or out of bounds).
    DockingOver,
}

impl EndReason {
    pub fn as_str(self) -> &'static str {
        match self {
            EndReason::CoverageReached => "coverage-reached",
            EndReason::MaxTime => "max-time",
            EndReason::Stopped => "stopped",
            EndReason::NoDeputies => "no-deputies",
            EndReason::DockingOver => "docking-over",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimEnd {
    pub reason: EndReason,
    pub tick: u64,
    pub t_s: f64,
}

impl Message for SimEnd {
    const KIND: u8 = 7;
    const NAME: &'static str = "SimEnd";
}

/// Deputy → dynamics server, at join (a query on `sim/join`): "this is the
/// scenario I fly". The server answers with a [`JoinVerdict`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JoinCheck {
    pub deputy: DeputyId,
    /// The deputy's fully resolved scenario, as TOML.
    pub scenario_toml: String,
}

impl Message for JoinCheck {
    const KIND: u8 = 13;
    const NAME: &'static str = "JoinCheck";
}

/// The server's answer: a deputy flying another scenario than the world's
/// is refused, with every differing field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JoinVerdict {
    pub accepted: bool,
    /// `section.key: deputy <value>, server <value>`, one per field.
    pub differences: Vec<String>,
}

impl Message for JoinVerdict {
    const KIND: u8 = 14;
    const NAME: &'static str = "JoinVerdict";
}
