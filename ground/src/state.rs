//! What the ground station knows of the fleet — each deputy's digest (its
//! latest telemetry, RTA timeline, records, snapshots) and every command
//! with its outcome — and the typed views built from it for the
//! operator's questions (`ground/query`: status, timeline, history). The
//! command line renders these views ([`crate::views`]); a web interface
//! can share them.

use halo_proto::command::{CommandBody, Outcome, RtaReport, Snapshot};
use halo_proto::downlink::RecordLog;
use halo_proto::health::{LinkHealth, LinkState, Node};
use halo_proto::operator::{DeputyStatus, FleetStatus, HistoryRow, TimelineRow, MAX_ROWS};
use halo_proto::telemetry::{RtaEvent, Telemetry};
use halo_proto::DeputyId;
use serde::Serialize;
use std::collections::BTreeMap;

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
    pub rta_timeline: Vec<TimelineRow>,
    /// The nodes this deputy last said it hears (its latest heartbeat).
    pub hears: Vec<Node>,
    /// Whether its latest heartbeat said it is in safe mode.
    pub safe_mode: bool,
    /// Its numbered records as received: duplicates, restarts, what it
    /// dropped on board, and (in `missing`) any gap still open.
    pub records: RecordLog,
    /// Record numbers never received, `[first, last]` (filled at the end).
    pub missing: Vec<(u64, u64)>,
    /// Its RTA configuration, from its last snapshot.
    pub rta: Option<RtaReport>,
    /// The last command it said it applied, from its last snapshot.
    pub last_applied_seq: Option<u64>,
    /// Each time the station asked for its state, why, and what came back.
    pub snapshots: Vec<SnapshotRecord>,
}

/// A snapshot the station asked a deputy for (`ground.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SnapshotRecord {
    /// `first heard` (this station's first contact: also after a station
    /// restart) or `link back` (the ground link returned from lost).
    pub cause: &'static str,
    /// The deputy's mission time in the snapshot (none before its first tick).
    pub t_s: Option<f64>,
    pub commands_answered: u64,
    /// Unix time the answer arrived, s.
    pub unix_s: f64,
}

/// One operator command and what became of it (`ground.json` → `commands`).
#[derive(Debug, Clone, Serialize)]
pub struct CommandRecord {
    pub seq: u64,
    /// The operator's request id (the same through resends and retries).
    pub request: u64,
    /// Who sent it (`station` for the station's own snapshot requests).
    pub operator: String,
    /// Unix time the station first sent it, s.
    pub sent_unix_s: f64,
    pub deputy: u32,
    /// Telemetry time of the deputy when the command was sent, if heard.
    pub sent_at_t_s: Option<f64>,
    pub command: CommandBody,
    /// `applied`, `refused` (by the deputy) or `no-answer`.
    pub status: &'static str,
    pub applied: bool,
    /// Why it was not applied, in words.
    pub reason: Option<String>,
    /// The typed outcome (refusal or missing answer), for scripts.
    pub outcome: Outcome,
    /// Times the station put it on the radio (1 + resends).
    pub sends: u32,
    /// The deputy's outcome when it came after the operator's timeout.
    pub late: Option<Outcome>,
}

/// A command sent, before its outcome is known.
#[derive(Debug, Clone)]
pub(crate) struct Sent {
    pub(crate) seq: u64,
    pub(crate) request: u64,
    pub(crate) operator: String,
    pub(crate) sent_unix_s: f64,
    pub(crate) deputy: u32,
    pub(crate) sent_at_t_s: Option<f64>,
    pub(crate) command: CommandBody,
    pub(crate) sends: u32,
}

impl Sent {
    pub(crate) fn record(self, outcome: Outcome) -> CommandRecord {
        CommandRecord {
            seq: self.seq,
            request: self.request,
            operator: self.operator,
            sent_unix_s: self.sent_unix_s,
            sends: self.sends,
            late: None,
            deputy: self.deputy,
            sent_at_t_s: self.sent_at_t_s,
            command: self.command,
            status: outcome.status(),
            applied: outcome.applied(),
            reason: outcome.reason(),
            outcome,
        }
    }
}

impl DeputyDigest {
    /// Deputy `id`'s digest in `fleet`, started if it is new.
    pub(crate) fn of(fleet: &mut BTreeMap<DeputyId, DeputyDigest>, id: DeputyId) -> &mut Self {
        fleet.entry(id).or_insert_with(|| DeputyDigest {
            id: id.0,
            ..Default::default()
        })
    }

    /// Keep `t` as the latest telemetry unless a newer one is held (a
    /// backlog arrives after newer records).
    pub(crate) fn keep_latest(&mut self, t: Telemetry) {
        if self.last.as_ref().is_none_or(|l| t.tick >= l.tick) {
            self.last = Some(t);
        }
    }
}

/// Take a deputy's snapshot into the station's fleet state.
pub(crate) fn resync(dg: &mut DeputyDigest, s: Snapshot, cause: &'static str) {
    dg.snapshots.push(SnapshotRecord {
        cause,
        t_s: s.telemetry.as_ref().map(|t| t.t_s),
        commands_answered: s.commands_answered,
        unix_s: halo_proto::health::unix_now_s(),
    });
    if let Some(t) = s.telemetry {
        dg.keep_latest(t);
    }
    dg.rta = s.rta;
    dg.last_applied_seq = s.last_applied_seq;
}

/// An RTA record as a timeline row.
pub fn timeline_row(ev: &RtaEvent) -> TimelineRow {
    let d: Vec<f64> = (0..3).map(|i| ev.u_act_n[i] - ev.u_des_n[i]).collect();
    TimelineRow {
        deputy: ev.deputy.0,
        t_s: ev.t_s,
        intervened: ev.intervened,
        binding: ev.binding.clone(),
        // ‖u_act − u_des‖₂, N.
        correction_n: d.iter().map(|x| x * x).sum::<f64>().sqrt(),
        fallback: ev.fallback.clone(),
    }
}

/// The status table: one row per deputy heard, from its digest and the
/// station's view of its ground link.
pub fn fleet_status(
    fleet: &BTreeMap<DeputyId, DeputyDigest>,
    health: &BTreeMap<DeputyId, LinkHealth>,
    station_up_s: f64,
) -> FleetStatus {
    let ids: std::collections::BTreeSet<DeputyId> =
        fleet.keys().chain(health.keys()).copied().collect();
    let deputies = ids
        .into_iter()
        .map(|id| {
            let dg = fleet.get(&id);
            let t = dg.and_then(|d| d.last.as_ref());
            let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let now = t.map(|t| t.t_s);
            let stepped_in = dg.map_or(0, |d| {
                d.rta_timeline
                    .iter()
                    .filter(|e| e.intervened && now.is_some_and(|n| e.t_s > n - 60.0 && e.t_s <= n))
                    .count() as u32
            });
            let budget = dg
                .and_then(|d| d.rta.as_ref())
                .filter(|r| r.fuel_limit.enabled)
                .map(|r| r.fuel_limit.budget_mps);
            DeputyStatus {
                id: id.0,
                mode: match t {
                    _ if dg.is_some_and(|d| d.safe_mode) => "safe",
                    None => "unheard",
                    Some(t) if t.parked => "parked",
                    Some(t) if t.overriding.is_some() => "override",
                    Some(_) => "autonomous",
                }
                .to_string(),
                overriding: t.and_then(|t| t.overriding),
                policy: t.map(|t| t.policy.clone()),
                t_s: now,
                r_hill_m: t.map(|t| t.r_hill_m),
                range_m: t.map(|t| norm(&t.r_hill_m)),
                speed_mps: t.map(|t| norm(&t.v_hill_mps)),
                delta_v_used_mps: t.map(|t| t.delta_v_used_mps),
                delta_v_budget_mps: budget,
                points_seen_own: t.map(|t| t.points_seen_own),
                coverage_fleet: t.map(|t| t.coverage_known),
                rta_stepped_in_last_60_s: stepped_in,
                rta_intervened_ticks: t.map(|t| t.rta_interventions),
                rta_binding: t.map(|t| t.rta_last_binding.clone()).unwrap_or_default(),
                ground_link: health.get(&id).map_or(LinkState::Lost, |h| h.state),
                links: t.map(|t| t.links.clone()).unwrap_or_default(),
                telemetry_records: dg.map_or(0, |d| d.telemetry_messages),
                records_missing: dg.map_or(0, |d| {
                    d.records.missing().iter().map(|(a, b)| b - a + 1).sum()
                }),
            }
        })
        .collect();
    FleetStatus {
        deputies,
        station_up_s,
    }
}

/// The RTA timeline of one deputy (or all), from `since_t_s`, in time
/// order: the latest [`MAX_ROWS`], and how many earlier ones were left off.
pub fn timeline(
    fleet: &BTreeMap<DeputyId, DeputyDigest>,
    deputy: Option<DeputyId>,
    since_t_s: Option<f64>,
) -> (Vec<TimelineRow>, u64) {
    let mut rows: Vec<TimelineRow> = fleet
        .iter()
        .filter(|(id, _)| deputy.is_none_or(|d| d == **id))
        .flat_map(|(_, d)| d.rta_timeline.iter())
        .filter(|e| since_t_s.is_none_or(|s| e.t_s >= s))
        .cloned()
        .collect();
    rows.sort_by(|a, b| a.t_s.total_cmp(&b.t_s).then(a.deputy.cmp(&b.deputy)));
    let left_off = rows.len().saturating_sub(MAX_ROWS);
    (rows.split_off(left_off), left_off as u64)
}

/// Every command, answered or still pending, in the order it was sent:
/// the latest [`MAX_ROWS`], and how many earlier ones were left off.
pub(crate) fn history<'a>(
    done: &[CommandRecord],
    pending: impl Iterator<Item = &'a Sent>,
) -> (Vec<HistoryRow>, u64) {
    let mut rows: Vec<HistoryRow> = done
        .iter()
        .map(|r| HistoryRow {
            seq: r.seq,
            request: r.request,
            operator: r.operator.clone(),
            deputy: r.deputy,
            sent_unix_s: r.sent_unix_s,
            sent_at_t_s: r.sent_at_t_s,
            command: r.command.clone(),
            status: r.status.to_string(),
            reason: r.reason.clone(),
            sends: r.sends,
            late_status: r.late.as_ref().map(|o| o.status().to_string()),
        })
        .chain(pending.map(|p| HistoryRow {
            seq: p.seq,
            request: p.request,
            operator: p.operator.clone(),
            deputy: p.deputy,
            sent_unix_s: p.sent_unix_s,
            sent_at_t_s: p.sent_at_t_s,
            command: p.command.clone(),
            status: "pending".to_string(),
            reason: None,
            sends: p.sends,
            late_status: None,
        }))
        .filter(|r| r.operator != "station")
        .collect();
    rows.sort_by(|a, b| {
        a.sent_unix_s
            .total_cmp(&b.sent_unix_s)
            .then(a.seq.cmp(&b.seq))
    });
    let left_off = rows.len().saturating_sub(MAX_ROWS);
    (rows.split_off(left_off), left_off as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_deputy_whose_heartbeat_says_safe_mode_is_shown_safe() {
        let mut fleet = BTreeMap::new();
        DeputyDigest::of(&mut fleet, DeputyId(1)).safe_mode = true;
        DeputyDigest::of(&mut fleet, DeputyId(2));
        let st = fleet_status(&fleet, &BTreeMap::new(), 1.0);
        let modes: Vec<&str> = st.deputies.iter().map(|d| d.mode.as_str()).collect();
        assert_eq!(modes, ["safe", "unheard"]);
    }
}
