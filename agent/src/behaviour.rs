//! What happens when something is lost: one table, in one place, with the
//! numbers of the scenario flown (`halo scenario loss`; the README carries
//! the default scenario's, and a test keeps the two the same).
//!
//! Every place that decides what happens on a loss is named here: the
//! deputy's sensor watch (`node.rs`), its link table and ground watch
//! (`links.rs`, `node.rs`), the cooperation window of the flight software,
//! the dynamics server's lockstep timeout and command hold, the zenoh
//! lease, the radio's reconnection, the store-and-forward downlink
//! (`radio.rs`), and the ground station's command timeout.

use halo_world::scenario::Scenario;
use serde::Serialize;

/// One row: a loss, how it is noticed, how soon, and what is done.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub lost: String,
    pub detected_by: String,
    pub after: String,
    pub response: String,
}

fn row(lost: &str, detected_by: &str, after: String, response: &str) -> Row {
    Row {
        lost: lost.to_string(),
        detected_by: detected_by.to_string(),
        after,
        response: response.to_string(),
    }
}

/// The table for scenario `sc` (zenoh lease `lease_ms`, as `--lease-ms`).
pub fn table(sc: &Scenario, lease_ms: u64) -> Vec<Row> {
    let l = &sc.links;
    let lease = lease_ms as f64 / 1000.0;
    let fleet_every = (sc.agents.fleet_period_s / sc.mission.dt_s)
        .round()
        .max(1.0);
    let window_s = (sc.agents.fleet_delay_ticks as f64 + 3.0 * fleet_every) * sc.mission.dt_s;
    vec![
        row(
            "ground link (ground ↔ deputy k)",
            "both ends, each on its own: no heartbeat (links.heartbeat_period_s), or zenoh's liveliness (the station's process gone, a reset, a lease expired)",
            format!(
                "degraded after {:.1} s, lost after {:.1} s of silence (links.degraded_after_s, links.lost_after_s); at once on a closed connection; a silent partition closes the connection after the lease, {lease:.1} s (--lease-ms)",
                l.degraded_after_s, l.lost_after_s
            ),
            "the deputy flies on within its last directives and constraint settings (nothing safety-relevant comes over the radio); telemetry and RTA records stay on board and are sent again, in order, until the station acknowledges them (at most links.buffer_records; beyond, the oldest are dropped, counted, and reported to the ground); commands cannot reach it",
        ),
        row(
            "ground link lost for long",
            "the deputy's ground watch, on mission time, once the link has been up (a deputy that never heard a station flies on)",
            format!("{:.0} s of mission time lost (agents.ground_lost_park_s)", sc.agents.ground_lost_park_s),
            "the deputy parks on the RTA's passively safe orbit (as the fuel latch does; its neighbours are told and stop counting on it); it leaves the orbit when the link is back",
        ),
        row(
            "crosslink (deputy j ↔ deputy k)",
            "both deputies: no heartbeat, or crosslink liveliness; and, on mission time, fleet messages older than the cooperation window",
            format!(
                "lost after {:.1} s of silence; the cooperation window is {window_s:.0} s of mission time (agents.fleet_delay_ticks + 3 fleet periods)",
                l.lost_after_s
            ),
            "the neighbour is non-cooperative: the full deputy–deputy barrier, on its state as the plant bus senses it; its intent is forgotten, so the viewpoint it claimed can be planned again; the ground links are untouched",
        ),
        row(
            "a link comes back",
            "the first heartbeat (zenoh reconnects a cut connection itself, every 0.1–1 s)",
            "one heartbeat period after the link heals, plus the reconnection".to_string(),
            "nominal again; the backlog of records is delivered in order and the station keeps each record once (by run and number); a parked deputy leaves its parking orbit; a neighbour cooperates again with its first fresh fleet message",
        ),
        row(
            "dynamics server, or the deputy's own sensors",
            "the deputy: no sensor reading",
            format!(
                "a warning every 10 s; stops after {:.0} s (agents.plant_lost_exit_s), exit status 3",
                sc.agents.plant_lost_exit_s
            ),
            "safe mode: it commands nothing (the server holds a missing command clock.hold_ticks ticks, then flies zero thrust), reports why (after 2 s its heartbeats say safe mode: `halo ground status` shows `safe`), and exits instead of waiting for ever; a restarted server (`halo dynamics --resume`, as `halo up` starts it) rebuilds the world from its journal, waits for the flying deputies to reconnect (one not back within clock.join_timeout_s is lost), and serves the tick it had not closed again, which each deputy answers with the command it already sent",
        ),
        row(
            "a deputy on the plant bus (hung or killed)",
            "the dynamics server: no command for the tick; liveliness",
            format!(
                "lockstep: {} ms per tick (clock.lockstep_timeout_ms); a killed process at once, a hung one after the lease",
                sc.clock.lockstep_timeout_ms
            ),
            "its last command is held clock.hold_ticks ticks, then zero thrust and torque; marked lost when its liveliness goes; the others fly on, and sense it as a non-cooperative neighbour",
        ),
        row(
            "an operator command's answer",
            "the ground station: no outcome yet; the operator: no station answering",
            format!(
                "the station sends it again every {:.1} s (links.command_resend_s) until the operator's --timeout-ms (at most 60 s); the operator asks again (same request id) while no station answers",
                l.command_resend_s
            ),
            "a deputy answers a command it has seen (same request or sequence number) with its first outcome and applies it once; without an outcome by the timeout the operator is answered `no-answer` (and a late outcome is still recorded in ground.json)",
        ),
        row(
            "the ground station (restarted, or a link back)",
            "the station: a deputy heard for the first time, or its link back from lost",
            "at once".to_string(),
            "the station asks the deputy for a snapshot (its telemetry now, RTA configuration, last command applied) and rebuilds its fleet state from it; its sequence numbers start at the wall clock, so none is reused",
        ),
        row(
            "no deputy, or a wrong --mission",
            "the dynamics server's join wait; the deputy's sensor watch",
            format!(
                "{:.0} s (clock.join_timeout_s); {:.0} s (agents.plant_lost_exit_s)",
                sc.clock.join_timeout_s, sc.agents.plant_lost_exit_s
            ),
            "the server refuses the empty run (non-zero exit, naming the mission and endpoint); the deputy stops, exit status 3, asking whether --mission is right",
        ),
        row(
            "agreement on the scenario",
            "the dynamics server's join check: the deputy sends its resolved scenario (sim/join)",
            "at join, before its first tick".to_string(),
            "a deputy flying another scenario is refused, every differing field named (`mission.seed: deputy 2, server 1`); it exits non-zero; summary.json → plant_bus.refused_joins",
        ),
    ]
}

/// The table as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from("| lost | detected by | after | what is done |\n|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            r.lost, r.detected_by, r.after, r.response
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_readme_carries_the_default_scenario_s_table() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
            .expect("README.md");
        let table = markdown(&table(&Scenario::default(), 10_000));
        assert!(
            readme.contains(&table),
            "README.md's behaviour-under-loss table is not `halo scenario loss`'s; paste this:\n{table}"
        );
    }

    #[test]
    fn the_table_follows_the_scenario() {
        let mut sc = Scenario::default();
        sc.links.lost_after_s = 7.5;
        sc.agents.ground_lost_park_s = 1234.0;
        let t = markdown(&table(&sc, 2_000));
        assert!(t.contains("lost after 7.5 s"), "{t}");
        assert!(t.contains("1234 s of mission time"), "{t}");
        assert!(t.contains("after the lease, 2.0 s"), "{t}");
    }
}
