//! The scenario's operator plan (`[[commands]]`) on a launched mission:
//! each command sent on mission time through the ground station, as
//! `halo ground …` sends it (resent by the station, asked again through a
//! restarted one), without holding up the launcher; every outcome goes to
//! `summary.json` → `commands`.

use halo_link::NetArgs;
use halo_proto::command::CommandBody;
use halo_proto::DeputyId;
use halo_world::scenario::operator::PlannedCommand;
use serde::{Deserialize, Serialize};
use std::time::Duration;
use tokio::task::JoinHandle;

/// One planned command and what became of it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlannedRecord {
    /// The operator's request id (the deputy's log has it too).
    pub request: u64,
    pub deputy: u32,
    pub command: CommandBody,
    /// Mission time it was planned for and sent at, s.
    pub planned_at_s: f64,
    pub sent_t_s: f64,
    pub sent_unix_s: f64,
    /// `applied`, `refused`, `no-answer` (the station's), or `error` (no
    /// station answered at all).
    pub status: String,
    /// The station's sequence number for it (none without an answer).
    pub seq: Option<u64>,
    pub reason: Option<String>,
    /// Seconds from sending to the outcome.
    pub took_s: f64,
}

/// The outcome (or why there is none) and the Unix time it came.
type Answer = (Result<halo_proto::command::CommandOutcome, String>, f64);

/// The plan and the commands in flight.
pub struct OperatorPlan {
    net: NetArgs,
    pending: Vec<PlannedCommand>,
    in_flight: Vec<(PlannedCommand, u64, f64, f64, JoinHandle<Answer>)>,
}

impl OperatorPlan {
    /// `net` reaches the ground station directly (the operator's console is
    /// on the ground: no deputy's link relay in between).
    pub fn new(plan: &[PlannedCommand], net: NetArgs) -> Self {
        let mut pending = plan.to_vec();
        pending.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        Self {
            net,
            pending,
            in_flight: Vec::new(),
        }
    }

    /// Send what is due at mission time `t_s`.
    pub fn advance(&mut self, t_s: f64) {
        while self.pending.first().is_some_and(|c| c.at_s <= t_s) {
            let c = self.pending.remove(0);
            let (net, body) = (self.net.clone(), c.command.clone());
            let timeout = Duration::from_secs_f64(c.timeout_s);
            let deputy = DeputyId(c.deputy);
            let request = halo_proto::operator::new_request_id();
            tracing::info!(deputy = c.deputy, request, command = ?c.command, t_s, "planned operator command sent");
            let task = tokio::spawn(async move {
                let a = halo_ground::operator::send_request(&net, request, deputy, body, timeout)
                    .await
                    .map_err(|e| e.to_string());
                (a, halo_proto::health::unix_now_s())
            });
            self.in_flight
                .push((c, request, t_s, halo_proto::health::unix_now_s(), task));
        }
    }

    /// Wait for every command in flight (each within its own timeout) and
    /// record it; commands never due are not sent.
    pub async fn finish(self) -> Vec<PlannedRecord> {
        let mut out = Vec::new();
        for (c, request, t_s, unix, task) in self.in_flight {
            // The operator's own timeout plus the station's margin, bounded.
            let wait = Duration::from_secs_f64(c.timeout_s + 5.0);
            let (answer, at) = match tokio::time::timeout(wait, task).await {
                Ok(Ok(a)) => a,
                Ok(Err(e)) => (
                    Err(format!("the operator task failed: {e}")),
                    halo_proto::health::unix_now_s(),
                ),
                Err(_) => (
                    Err("no outcome within the operator's timeout".to_string()),
                    halo_proto::health::unix_now_s(),
                ),
            };
            let took_s = at - unix;
            let (status, seq, reason) = match answer {
                Ok(o) => (
                    o.outcome.status().to_string(),
                    Some(o.seq),
                    o.outcome.reason(),
                ),
                Err(e) => ("error".to_string(), None, Some(e)),
            };
            out.push(PlannedRecord {
                request,
                deputy: c.deputy,
                command: c.command,
                planned_at_s: c.at_s,
                sent_t_s: t_s,
                sent_unix_s: unix,
                status,
                seq,
                reason,
                took_s,
            });
        }
        out
    }
}
