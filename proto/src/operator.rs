//! Operator ↔ ground station, on the radio:
//!
//! * the operator's request to send a command to one deputy, a zenoh query
//!   on `ground/command`; the station answers with the deputy's
//!   [`CommandOutcome`] (or its own [`crate::command::Outcome::NoAnswer`]);
//! * the operator's questions about the fleet ([`StationQuery`]: status,
//!   the RTA timeline, the command history), a zenoh query on
//!   `ground/query`, answered from the station's own state
//!   ([`StationAnswer`]); nothing goes to the deputies.
//!
//! This hop is where the operator's identity and authorisation live: an
//! operator's command goes to `ground/command/<user>`, and on a secured
//! radio only the operator logged in as `<user>` may query that key (the
//! router's access control), so the station reads who asks from the key.

use crate::command::CommandBody;
#[cfg(doc)]
use crate::command::CommandOutcome;
use crate::health::{LinkState, LinkView};
use crate::telemetry::BindingConstraint;
use crate::wire::Message;
use crate::DeputyId;
use serde::{Deserialize, Serialize};

/// Operator → ground station: please send `body` to `deputy` and tell me
/// what it said.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatorRequest {
    /// The operator's id for this command ([`new_request_id`]): the same
    /// when the operator asks again, so the deputy applies it once.
    pub request: u64,
    pub deputy: DeputyId,
    pub body: CommandBody,
    /// How long the station waits for the deputy's answer, ms.
    pub timeout_ms: u32,
}

impl Message for OperatorRequest {
    const KIND: u8 = 9;
    const NAME: &'static str = "OperatorRequest";
}

/// Operator → ground station: a question about the fleet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StationQuery {
    /// One row per deputy the station has heard.
    Status,
    /// When and why the RTA stepped in (and out), oldest first.
    Timeline {
        deputy: Option<DeputyId>,
        /// Only entries at or after this mission time, s.
        since_t_s: Option<f64>,
    },
    /// Every command the station sent, and what became of it.
    History,
}

impl Message for StationQuery {
    const KIND: u8 = 15;
    const NAME: &'static str = "StationQuery";
}

/// Ground station → operator: the answer to a [`StationQuery`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StationAnswer {
    Status(FleetStatus),
    /// The latest [`MAX_ROWS`] rows at most; `left_off` earlier ones matched.
    Timeline {
        rows: Vec<TimelineRow>,
        left_off: u64,
    },
    History {
        rows: Vec<HistoryRow>,
        left_off: u64,
    },
}

/// Rows one answer carries at most (a message stays under the wire's limit).
pub const MAX_ROWS: usize = 4000;

impl Message for StationAnswer {
    const KIND: u8 = 16;
    const NAME: &'static str = "StationAnswer";
}

/// The fleet as the station knows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetStatus {
    pub deputies: Vec<DeputyStatus>,
    /// Seconds the station has been up (wall clock).
    pub station_up_s: f64,
}

/// One deputy as the station knows it: from its latest telemetry (none
/// heard yet: the `Option`s are empty), its RTA records, its last
/// snapshot, and the station's own view of its ground link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeputyStatus {
    pub id: u32,
    /// `autonomous` (its own primary flies), `override` (the operator's:
    /// `overriding` says which), `parked` (on the RTA's passively safe
    /// orbit: an override, the fuel latch or the ground lost), `safe` (no
    /// sensor data for a while: no thrust; its heartbeat says so), or
    /// `unheard`.
    pub mode: String,
    pub overriding: Option<crate::OverrideCommand>,
    /// What flies: the policy set's name, or the controller's.
    pub policy: Option<String>,
    /// Mission time of the latest telemetry, s.
    pub t_s: Option<f64>,
    pub r_hill_m: Option<[f64; 3]>,
    pub range_m: Option<f64>,
    pub speed_mps: Option<f64>,
    pub delta_v_used_mps: Option<f64>,
    /// The RTA's Δv budget, when its fuel limit is on (from a snapshot).
    pub delta_v_budget_mps: Option<f64>,
    pub points_seen_own: Option<u32>,
    /// The fleet's coverage as this deputy knows it, fraction.
    pub coverage_fleet: Option<f64>,
    /// Times the RTA stepped in during the last 60 s of mission time.
    pub rta_stepped_in_last_60_s: u32,
    /// Ticks the RTA has changed the primary's command, in all.
    pub rta_intervened_ticks: Option<u64>,
    /// The constraints binding at the latest intervention.
    pub rta_binding: Vec<String>,
    /// The station's view of this deputy's ground link.
    pub ground_link: LinkState,
    /// The deputy's view of each of its links (latest telemetry).
    pub links: Vec<LinkView>,
    pub telemetry_records: u64,
    /// Record numbers the station knows it is missing.
    pub records_missing: u64,
}

/// One RTA decision that changed whether the filter intervenes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimelineRow {
    pub deputy: u32,
    pub t_s: f64,
    /// Stepped in (true) or out (false).
    pub intervened: bool,
    /// The binding constraints, with their barrier value h.
    pub binding: Vec<BindingConstraint>,
    /// Size of the correction ‖u_act − u_des‖, N.
    pub correction_n: f64,
    pub fallback: Option<String>,
}

/// One command the station sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    pub seq: u64,
    pub request: u64,
    pub operator: String,
    pub deputy: u32,
    /// Unix time the station sent it, s.
    pub sent_unix_s: f64,
    /// The deputy's mission time then (its latest telemetry), s.
    pub sent_at_t_s: Option<f64>,
    pub command: CommandBody,
    /// `applied`, `refused`, `no-answer`, or `pending`.
    pub status: String,
    pub reason: Option<String>,
    pub sends: u32,
    /// The deputy's outcome when it came after the operator's timeout.
    pub late_status: Option<String>,
}

/// Who the operator says it is on an insecure radio (no login): the
/// login name of the account, made a plain key chunk.
pub fn operator_name() -> crate::keys::UserName {
    let login = std::env::var("USER")
        .or_else(|_| std::env::var("LOGNAME"))
        .ok()
        // `station` names the station's own requests in its history.
        .filter(|l| l != "station")
        .unwrap_or_else(|| "operator".to_string());
    crate::keys::UserName::sanitized(&login)
}

/// A fresh request id: the wall clock in µs (44 bits) with the process id
/// in the top 20 bits, so two operators (or two commands) do not collide.
pub fn new_request_id() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static LAST: AtomicU64 = AtomicU64::new(0);
    let us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0);
    // Never the same twice in one process, even within one microsecond.
    let prev = LAST
        .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |p| {
            Some(p.max(us) + 1)
        })
        .unwrap_or(us);
    let mine = prev.max(us) + 1;
    (mine & ((1 << 44) - 1)) | ((u64::from(std::process::id()) & 0xF_FFFF) << 44)
}

#[cfg(test)]
mod tests {
    #[test]
    fn request_ids_do_not_repeat() {
        let ids: std::collections::BTreeSet<u64> =
            (0..1000).map(|_| super::new_request_id()).collect();
        assert_eq!(ids.len(), 1000);
    }
}
