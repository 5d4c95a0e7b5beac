//! The explainable record of one filter step.

use serde::Serialize;

/// How the filter produced u_act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverPath {
    /// u_des satisfied every row: passed through without a solve.
    Pass,
    /// Exact small-QP projection (every constraint held).
    Exact,
    /// Weighted slack QP (some soft constraints relaxed): exact active set,
    /// clarabel if that does not conclude.
    Slack,
    /// A backup controller flew instead.
    Backup,
}

/// One constraint row at the decision.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowReport {
    pub name: String,
    pub h: f64,
    pub slack: f64,
}

/// The explainable record of one filter step.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Decision {
    pub intervened: bool,
    pub u_des: [f64; 3],
    pub u_act: [f64; 3],
    /// ‖u_act − u_des‖, N.
    pub deviation_n: f64,
    /// Constraints binding at u_act (or violated by u_des), with h.
    pub binding: Vec<RowReport>,
    /// Total slack used on soft constraints.
    pub slack_used: f64,
    pub path: Option<SolverPath>,
    /// Why a backup flew, if one did.
    pub fallback: Option<String>,
    /// How far (0–1) the sampled-data guard moved the command toward
    /// coasting or braking, if it acted.
    pub guard_blend: Option<f64>,
    pub solve_time_us: f64,
    /// Lowest h among the rows, and whose.
    pub min_h: f64,
    pub min_h_name: String,
}

impl Decision {
    pub fn binding_names(&self) -> Vec<String> {
        self.binding.iter().map(|b| b.name.clone()).collect()
    }
}
