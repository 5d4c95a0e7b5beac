//! What the operator sees, built from the typed reports of `halo-proto`:
//! pure functions shared by the command line and (later) a web interface.

use halo_proto::command::{Answer, CommandOutcome, Outcome, RtaReport};
use halo_proto::operator::{DeputyStatus, FleetStatus, HistoryRow, TimelineRow};
use std::fmt::Write;

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.digits$}"))
}

/// One constraint's help card: what it protects and how, kind and rank,
/// every parameter with unit, range, default and current value.
pub fn constraint_card(deputy: u32, c: &halo_proto::command::ConstraintReport) -> String {
    let mut s = String::new();
    let kind = if c.hard {
        "hard: never relaxed, cannot be disabled"
    } else {
        "soft"
    };
    let rank = c.rank.map(|r| format!(", rank {r}")).unwrap_or_default();
    let _ = writeln!(
        s,
        "{} (deputy {deputy}: {kind}{rank}, {})",
        c.name,
        if c.enabled { "on" } else { "off" }
    );
    let _ = writeln!(s, "  {}", c.help);
    for p in &c.params {
        let _ = writeln!(
            s,
            "  - {} = {} {} (range {} … {}; default {}): {}",
            p.name, p.value, p.unit, p.min, p.max, p.default, p.doc
        );
    }
    s
}

/// The fleet status as a table, one row per deputy.
/// The columns of a fleet status row (`status`, `watch`).
pub const STATUS_COLUMNS: [&str; 14] = [
    "id",
    "mode",
    "policy",
    "t [s]",
    "range [m]",
    "v [m/s]",
    "Δv [m/s]",
    "pts",
    "fleet",
    "RTA 60s",
    "RTA",
    "binding",
    "ground",
    "links",
];

/// One deputy's status row, a cell per [`STATUS_COLUMNS`].
pub fn status_cells(d: &DeputyStatus) -> [String; 14] {
    let dv = match (d.delta_v_used_mps, d.delta_v_budget_mps) {
        (Some(u), Some(b)) => format!("{u:.2}/{b:.1}"),
        (Some(u), None) => format!("{u:.2}"),
        _ => "-".into(),
    };
    let links: Vec<String> = d
        .links
        .iter()
        .map(|l| format!("{}:{}", l.peer, l.state))
        .collect();
    [
        d.id.to_string(),
        match &d.overriding {
            Some(o) if d.mode == "override" => o.to_string(),
            _ => d.mode.clone(),
        },
        d.policy.clone().unwrap_or_else(|| "-".to_string()),
        opt(d.t_s, 0),
        opt(d.range_m, 1),
        opt(d.speed_mps, 3),
        dv,
        d.points_seen_own.map_or("-".to_string(), |p| p.to_string()),
        d.coverage_fleet
            .map_or("-".to_string(), |c| format!("{:.1}%", 100.0 * c)),
        d.rta_stepped_in_last_60_s.to_string(),
        d.rta_intervened_ticks
            .map_or("-".to_string(), |n| n.to_string()),
        if d.rta_binding.is_empty() {
            "-".to_string()
        } else {
            d.rta_binding.join(",")
        },
        d.ground_link.to_string(),
        links.join(" "),
    ]
}

pub fn status_table(f: &FleetStatus) -> String {
    let mut s = String::new();
    let row = |s: &mut String, c: &[&str]| {
        let _ = writeln!(
            s,
            "{:>3} {:<16} {:<11} {:>8} {:>9} {:>8} {:>12} {:>5} {:>6} {:>9} {:>7} {:<22} {:<8} {}",
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[13]
        );
    };
    row(&mut s, &STATUS_COLUMNS);
    for d in &f.deputies {
        let cells = status_cells(d);
        let cells: Vec<&str> = cells.iter().map(String::as_str).collect();
        row(&mut s, &cells);
    }
    if f.deputies.is_empty() {
        let _ = writeln!(s, "(the station has heard no deputy yet)");
    }
    s
}

/// The RTA timeline as a table.
/// The columns of an RTA timeline row (`timeline`, `watch`).
pub const TIMELINE_COLUMNS: [&str; 6] = ["t [s]", "id", "", "|Δu| [N]", "fallback", "binding (h)"];

/// One timeline row, a cell per [`TIMELINE_COLUMNS`].
pub fn timeline_cells(r: &TimelineRow) -> [String; 6] {
    let binding: Vec<String> = r
        .binding
        .iter()
        .map(|b| format!("{} ({:.3})", b.name, b.h))
        .collect();
    [
        format!("{:.1}", r.t_s),
        r.deputy.to_string(),
        if r.intervened { "stepped in" } else { "out" }.to_string(),
        format!("{:.5}", r.correction_n),
        r.fallback.clone().unwrap_or_else(|| "-".to_string()),
        if binding.is_empty() {
            "-".to_string()
        } else {
            binding.join(", ")
        },
    ]
}

pub fn timeline_table(rows: &[TimelineRow], left_off: u64) -> String {
    let mut s = String::new();
    if left_off > 0 {
        let _ = writeln!(s, "({left_off} earlier entries left off; use --since)");
    }
    let row = |s: &mut String, c: &[&str]| {
        let _ = writeln!(
            s,
            "{:>9} {:>3} {:<9} {:>12} {:<10} {}",
            c[0], c[1], c[2], c[3], c[4], c[5]
        );
    };
    row(&mut s, &TIMELINE_COLUMNS);
    for r in rows {
        let cells = timeline_cells(r);
        let cells: Vec<&str> = cells.iter().map(String::as_str).collect();
        row(&mut s, &cells);
    }
    if rows.is_empty() {
        let _ = writeln!(s, "(no RTA intervention recorded)");
    }
    s
}

/// The command history as a table.
pub fn history_table(rows: &[HistoryRow], left_off: u64) -> String {
    let mut s = String::new();
    if left_off > 0 {
        let _ = writeln!(s, "({left_off} earlier commands left off)");
    }
    let _ = writeln!(
        s,
        "{:>18} {:<12} {:>3} {:>8} {:<10} {:>5}  command — reason",
        "seq", "operator", "id", "t [s]", "outcome", "sends"
    );
    for r in rows {
        let status = match &r.late_status {
            Some(l) => format!("{}→{l}", r.status),
            None => r.status.clone(),
        };
        let _ = writeln!(
            s,
            "{:>18} {:<12} {:>3} {:>8} {:<10} {:>5}  {}{}",
            r.seq,
            r.operator,
            r.deputy,
            opt(r.sent_at_t_s, 0),
            status,
            r.sends,
            r.command,
            r.reason
                .as_ref()
                .map(|x| format!(" — {x}"))
                .unwrap_or_default()
        );
    }
    if rows.is_empty() {
        let _ = writeln!(s, "(no command sent yet)");
    }
    s
}

/// A deputy's RTA configuration as a table: rank, constraint, kind, on,
/// parameters with units; then the fuel limit.
pub fn rta_table(deputy: u32, r: &RtaReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "deputy {deputy}: constraint set `{}`", r.set);
    let _ = writeln!(
        s,
        "{:<4} {:<24} {:<5} {:<4} parameters",
        "rank", "constraint", "kind", "on"
    );
    for c in &r.constraints {
        let rank = c.rank.map(|r| r.to_string()).unwrap_or_else(|| "-".into());
        let kind = if c.hard { "hard" } else { "soft" };
        let on = if c.enabled { "yes" } else { "no" };
        let params: Vec<String> = c
            .params
            .iter()
            .map(|p| {
                let unit = if p.unit.is_empty() {
                    String::new()
                } else {
                    format!(" {}", p.unit)
                };
                format!("{}={}{unit}", p.name, p.value)
            })
            .collect();
        let _ = writeln!(
            s,
            "{rank:<4} {:<24} {kind:<5} {on:<4} {}",
            c.name,
            params.join(", ")
        );
    }
    let f = &r.fuel_limit;
    if f.enabled {
        let _ = writeln!(
            s,
            "fuel limit: {} m/s budget{}",
            f.budget_mps,
            if f.latched {
                " (latched: parked on a natural-motion trajectory)"
            } else {
                ""
            }
        );
    }
    s
}

/// One line on an outcome: `deputy 2: applied (seq 17)`,
/// `deputy 2: refused: …`, `deputy 7: not applied: no answer …`.
pub fn outcome_line(o: &CommandOutcome) -> String {
    let d = o.deputy;
    match &o.outcome {
        Outcome::Applied(Some(Answer::OverrideFlown(f))) => {
            format!("deputy {d}: applied (seq {}); {f}", o.seq)
        }
        Outcome::Applied(_) => format!("deputy {d}: applied (seq {})", o.seq),
        Outcome::Refused(r) => format!("deputy {d}: refused: {r}"),
        Outcome::NoAnswer(n) => format!("deputy {d}: not applied: {n}"),
    }
}

/// An outcome as one JSON object for scripts: `status` (applied, refused,
/// no-answer), `applied`, `answered`, `reason` in words, the typed
/// `refusal` or `no_answer`, and `detail` (a query's answer).
pub fn outcome_json(o: &CommandOutcome) -> serde_json::Value {
    let (refusal, no_answer, detail) = match &o.outcome {
        Outcome::Applied(Some(Answer::RtaConfig(r))) => (None, None, serde_json::to_value(r).ok()),
        Outcome::Applied(Some(Answer::Snapshot(s))) => (None, None, serde_json::to_value(s).ok()),
        Outcome::Applied(Some(Answer::OverrideFlown(f))) => {
            (None, None, serde_json::to_value(f).ok())
        }
        // Its length is what a script wants to see; `halo ground coa` reads the journal itself.
        Outcome::Applied(Some(Answer::Journal(j))) => (
            None,
            None,
            Some(
                serde_json::json!({ "deputy": j.deputy.0, "inputs": j.inputs.len(), "last_tick": j.last_tick() }),
            ),
        ),
        Outcome::Applied(None) => (None, None, None),
        Outcome::Refused(r) => (serde_json::to_value(r).ok(), None, None),
        Outcome::NoAnswer(n) => (None, serde_json::to_value(n).ok(), None),
    };
    serde_json::json!({
        "deputy": o.deputy.0,
        "seq": o.seq,
        "status": o.outcome.status(),
        "applied": o.outcome.applied(),
        "answered": o.outcome.answered(),
        "reason": o.outcome.reason(),
        "refusal": refusal,
        "no_answer": no_answer,
        "detail": detail,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_proto::command::{ConstraintReport, FuelLimitReport, NoAnswer, ParamReport, Refusal};
    use halo_proto::DeputyId;

    fn report() -> RtaReport {
        RtaReport {
            set: "multi".into(),
            constraints: vec![
                ConstraintReport {
                    name: "chief_collision".into(),
                    hard: true,
                    enabled: true,
                    rank: None,
                    help: "keeps out".into(),
                    params: vec![ParamReport {
                        name: "radius_m".into(),
                        unit: "m".into(),
                        value: 10.0,
                        default: 10.0,
                        min: 1.0,
                        max: 1000.0,
                        doc: "radius".into(),
                    }],
                },
                ConstraintReport {
                    name: "sun_keep_out".into(),
                    hard: false,
                    enabled: false,
                    rank: Some(3),
                    help: String::new(),
                    params: vec![],
                },
            ],
            sampled_data_guard: true,
            fuel_limit: FuelLimitReport {
                enabled: true,
                budget_mps: 20.0,
                latched: true,
            },
        }
    }

    #[test]
    fn the_rta_table_shows_rank_kind_state_parameters_and_the_fuel_latch() {
        let t = rta_table(2, &report());
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "deputy 2: constraint set `multi`");
        assert!(
            lines[2].starts_with("-    chief_collision")
                && lines[2].contains("hard  yes  radius_m=10 m")
        );
        assert!(lines[3].starts_with("3    sun_keep_out") && lines[3].contains("soft  no"));
        assert!(lines[4].contains("20 m/s budget (latched"));
    }

    #[test]
    fn outcomes_read_the_same_in_words_and_in_json() {
        let refused = CommandOutcome {
            deputy: DeputyId(2),
            seq: 5,
            outcome: Outcome::Refused(Refusal::HardConstraint {
                constraint: "deputy_collision".into(),
            }),
        };
        assert!(
            outcome_line(&refused).starts_with("deputy 2: refused: `deputy_collision` is a hard")
        );
        let j = outcome_json(&refused);
        assert_eq!(
            (
                j["status"].as_str(),
                j["applied"].as_bool(),
                j["answered"].as_bool()
            ),
            (Some("refused"), Some(false), Some(true))
        );
        assert_eq!(
            j["refusal"]["HardConstraint"]["constraint"],
            "deputy_collision"
        );
        let silent = CommandOutcome {
            deputy: DeputyId(7),
            seq: 6,
            outcome: Outcome::NoAnswer(NoAnswer::Timeout {
                deputy: DeputyId(7),
                waited_ms: 300,
            }),
        };
        let j = outcome_json(&silent);
        assert_eq!(j["answered"], false);
        assert!(j["reason"]
            .as_str()
            .unwrap()
            .contains("no answer from deputy 7"));
        let shown = CommandOutcome {
            deputy: DeputyId(1),
            seq: 7,
            outcome: Outcome::Applied(Some(Answer::RtaConfig(report()))),
        };
        let j = outcome_json(&shown);
        assert_eq!(j["detail"]["constraints"][1]["enabled"], false);
        assert_eq!(outcome_line(&shown), "deputy 1: applied (seq 7)");
    }
}
