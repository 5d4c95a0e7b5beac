//! The radio's links fail one at a time: a ground outage leaves the
//! crosslinks alone, and a cut crosslink leaves both ground links alone.

use crate::harness::*;
use halo_link::proxy::{FaultProxy, LinkFault};
use serde_json::Value;
use std::time::Duration;

/// Ticks deputy `id` counted neighbour `peer` as (non-)cooperative, from
/// the summary's RTA records.
fn cooperation(s: &Value, id: u64, peer: u64) -> (u64, u64) {
    let r = s["rta"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["id"] == id)
        .unwrap_or_else(|| panic!("no RTA record for deputy {id}"));
    cooperation_in(r, peer)
}

/// The same from one RTA record (`agent-<id>.json` → `rta`).
fn cooperation_in(r: &Value, peer: u64) -> (u64, u64) {
    let p = peer.to_string();
    (
        r["cooperative_ticks"][&p].as_u64().unwrap_or(0),
        r["non_cooperative_ticks"][&p].as_u64().unwrap_or(0),
    )
}

#[test]
fn a_ground_outage_leaves_the_crosslinks_cooperating() {
    // The ground station is SIGKILLed as soon as the fleet hears it. The
    // deputies' crosslinks are their own connections, so each keeps its
    // neighbours cooperative for the whole mission: exactly the ticks before
    // the first fleet message arrives are non-cooperative, as in a run with
    // the ground up (the same seed's in-process mission says how many).
    let dir = test_dir("ground-outage");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 3000.0\nend_on_coverage = false\n[agents]\nground_lost_park_s = 1e9\n",
    );
    // (Parking after a long ground outage is another test's: here the
    // deputies fly on, so their cooperation can be compared.)
    let mut p = up("ground-outage", &dir, &["--scenario", sc.to_str().unwrap()]);
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    let ground = procs["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["role"] == "ground")
        .and_then(|r| r["pid"].as_i64())
        .expect("the ground station's pid") as i32;
    // Once the last deputy hears the station, kill it.
    wait_for_log(
        &dir.join("run/logs/agent-3.log"),
        "link nominal deputy=3 link=ground",
        Duration::from_secs(60),
    );
    // SAFETY: kill(2) on a pid our own launcher started.
    assert_eq!(unsafe { libc::kill(ground, libc::SIGKILL) }, 0);
    // The launcher reports the dead station as a failure; the mission flew.
    assert!(!p.wait(LONG).success());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["steps"], 3000);
    assert_eq!(s["hard_violations"], 0);
    let sc = halo_world::scenario::Scenario::load(&dir.join("run/scenario.toml")).unwrap();
    let inproc = halo_mission::fly(&sc).unwrap();
    for id in 1..=3u64 {
        for peer in (1..=3u64).filter(|&q| q != id) {
            let (coop, non) = cooperation(&s, id, peer);
            let want = inproc.rta[id as usize - 1].non_cooperative_ticks[&(peer as u32)];
            assert_eq!(
                non, want,
                "deputy {id} lost deputy {peer} (cooperative {coop}, non-cooperative {non})"
            );
            assert_eq!(coop + non, 3000, "deputy {id} about {peer}");
            // Link health agrees: the crosslink never left nominal…
            let cross = link_record(&s["links"], id, Some(peer));
            assert_eq!(cross["transitions"].as_array().unwrap().len(), 1, "{cross}");
        }
        // …while the ground link went down at once (the station's process
        // died: its connection closed).
        let ground = link_record(&s["links"], id, None);
        let last = ground["transitions"].as_array().unwrap().last().unwrap();
        assert_eq!(
            (last["to"].as_str(), last["cause"]["kind"].as_str()),
            (Some("lost"), Some("disconnected")),
            "{ground}"
        );
    }
}

#[test]
fn a_cut_crosslink_leaves_both_ground_links_alone() {
    // Deputy 2 reaches deputy 1 only through a relay the test controls;
    // the relay black-holes that crosslink for 3 s of a real-time run. Each
    // deputy then counts the other non-cooperative (full barrier), and
    // cooperative again once the link heals; the ground hears every
    // telemetry message of both, and neither ground link goes down.
    let dir = test_dir("crosslink-cut");
    let (mut p, procs, keys) = up_leaving_room(
        "crosslink-cut",
        &dir,
        "[mission]\nmax_time_s = 2400.0\nend_on_coverage = false\n[agents]\ncount = 2\n[clock]\nmode = \"realtime\"\nfactor = 200.0\n",
        1,
        2,
    );
    let rt = runtime();
    let deputy1: std::net::SocketAddr = crosslinks(&procs)[0]
        .trim_start_matches("tcp/")
        .parse()
        .unwrap();
    let relay = rt
        .block_on(FaultProxy::start("127.0.0.1:0".parse().unwrap(), deputy1))
        .unwrap();
    let mut two = hand_started_agent(
        &dir,
        &procs,
        2,
        &keys,
        HandStart {
            peers: Some(&[relay.endpoint()]),
            ..Default::default()
        },
    );
    wait_for_log(
        &dir.join("agent2.out"),
        "crosslinks up",
        Duration::from_secs(30),
    );
    std::thread::sleep(Duration::from_secs(2));
    relay.set(LinkFault::BlackHole);
    std::thread::sleep(Duration::from_secs(3));
    relay.set(LinkFault::None);
    assert!(p.wait(LONG).success(), "{}", p.output());
    assert!(
        two.wait(Duration::from_secs(30)).success(),
        "{}",
        two.output()
    );
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["hard_violations"], 0);
    // The cut lasted 3 s of wall time: at the tick rate the run kept (up to
    // the clock's 200 Hz), that many ticks; 2 s before it, the rest after.
    let hand_started = read_json(&dir.join("agent-2.json"));
    let rate_hz = s["timing"]["tick_rate_hz"].as_f64().unwrap();
    let (cut_ticks, before_ticks) = (3.0 * rate_hz, 2.0 * rate_hz);
    for id in [1u64, 2] {
        let (coop, non) = if id == 1 {
            cooperation(&s, 1, 2)
        } else {
            cooperation_in(&hand_started["rta"], 1)
        };
        assert!(
            non as f64 >= 0.6 * cut_ticks,
            "deputy {id} barely noticed the cut ({cut_ticks:.0} ticks): {non} non-cooperative ticks"
        );
        // Without a heal it would cooperate for the 2 s before the cut only.
        assert!(
            coop as f64 >= 2.0 * before_ticks,
            "deputy {id} never cooperated again after the heal: {coop} cooperative ticks"
        );
    }
    // Link health: each deputy saw the crosslink degrade, then go lost
    // (by silence: a black hole closes no connection), then come back; the
    // times follow `[links]` (0.2 s heartbeats, degraded after 0.6 s,
    // lost after 2 s of silence).
    for (id, links) in [(1u64, &s["links"]), (2, &hand_started["links"])] {
        let peer = if id == 1 { 2 } else { 1 };
        let cross = link_record(links, id, Some(peer));
        let tr: Vec<(&str, &str)> = cross["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["from"].as_str().unwrap(), t["to"].as_str().unwrap()))
            .collect();
        assert_eq!(
            tr,
            [
                ("lost", "nominal"),
                ("nominal", "degraded"),
                ("degraded", "lost"),
                ("lost", "nominal")
            ],
            "deputy {id}'s crosslink: {cross}"
        );
        let t = &cross["transitions"];
        let (degraded, lost, back) = (&t[1], &t[2], &t[3]);
        assert_eq!(degraded["cause"]["kind"], "silent");
        assert_eq!(lost["cause"]["kind"], "silent");
        let wall = |v: &Value| v["wall_s"].as_f64().unwrap();
        let last_heard = wall(degraded) - degraded["cause"]["for_s"].as_f64().unwrap();
        let detected = wall(lost) - last_heard;
        assert!(
            (2.0..2.6).contains(&detected),
            "deputy {id}: lost {detected:.2} s after the last heartbeat"
        );
        let recovered = wall(back) - (last_heard + 3.0);
        assert!(
            (-0.3..1.5).contains(&recovered),
            "deputy {id}: nominal {recovered:.2} s after the heal"
        );
        // Its ground link never left nominal.
        let ground = link_record(links, id, None);
        assert_eq!(
            ground["transitions"].as_array().unwrap().len(),
            1,
            "deputy {id}'s ground link: {ground}"
        );
    }
    // The ground links: every telemetry message of both deputies arrived,
    // and neither went down before the mission's end.
    let g = read_json(&dir.join("run/ground.json"));
    let steps = s["steps"].as_u64().unwrap();
    for id in [1u64, 2] {
        let d = g["deputies"]
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["id"] == id)
            .unwrap_or_else(|| panic!("the ground never heard deputy {id}"));
        let joined = agent(&s, id)["joined_at_s"].as_f64().unwrap_or(0.0) as u64;
        let expected = (joined..steps).filter(|t| t % 10 == 0).count() as u64;
        assert_eq!(
            d["telemetry_messages"], expected,
            "deputy {id}'s ground link"
        );
        let downs: Vec<&Value> = d["radio_events"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["up"] == false)
            .collect();
        assert!(
            downs.len() <= 1
                && downs
                    .iter()
                    .all(|e| e["last_t_s"].as_f64() >= Some((steps - 10) as f64)),
            "deputy {id}'s ground link went down during the cut: {:?}",
            d["radio_events"]
        );
    }
}

/// Deputy `id`'s record of its link to `peer` (None: the ground) in a
/// `links` list (summary.json or agent-<id>.json).
fn link_record(links: &Value, id: u64, peer: Option<u64>) -> &Value {
    let want_peer = match peer {
        Some(p) => serde_json::json!({ "deputy": p }),
        None => serde_json::json!("ground"),
    };
    links
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["seen_by"] == serde_json::json!({ "deputy": id }) && l["peer"] == want_peer)
        .unwrap_or_else(|| panic!("no record of deputy {id}'s link to {want_peer}: {links}"))
}

#[test]
fn telemetry_sent_while_the_ground_link_is_down_reaches_the_ground_in_full() {
    // Deputy 2 reaches the ground station through a relay the test
    // controls: its ground link is black-holed for 3 s (longer than
    // `links.lost_after_s`, shorter than the lease), then reset for 2 s (the
    // connection torn down; zenoh reconnects). Its records wait on board
    // and are sent again until acknowledged: the ground ends with every
    // telemetry record, no gap, and the deputy with none unacknowledged.
    let dir = test_dir("store-forward");
    let (mut p, procs, keys) = up_leaving_room(
        "store-forward",
        &dir,
        "[mission]\nmax_time_s = 2400.0\nend_on_coverage = false\n[agents]\ncount = 2\nground_lost_park_s = 100.0\n[clock]\nmode = \"realtime\"\nfactor = 200.0\n",
        1,
        2,
    );
    let rt = runtime();
    let ground: std::net::SocketAddr = procs["radio"]
        .as_str()
        .unwrap()
        .trim_start_matches("tcp/")
        .parse()
        .unwrap();
    let relay = rt
        .block_on(FaultProxy::start("127.0.0.1:0".parse().unwrap(), ground))
        .unwrap();
    let mut two = hand_started_agent(
        &dir,
        &procs,
        2,
        &keys,
        HandStart {
            radio: Some(&relay.endpoint()),
            ..Default::default()
        },
    );
    wait_for_log(
        &dir.join("agent2.out"),
        "link nominal deputy=2 link=ground",
        Duration::from_secs(30),
    );
    std::thread::sleep(Duration::from_secs(1));
    relay.set(LinkFault::BlackHole);
    std::thread::sleep(Duration::from_secs(3));
    relay.set(LinkFault::None);
    std::thread::sleep(Duration::from_secs(1));
    relay.set(LinkFault::Reset);
    std::thread::sleep(Duration::from_secs(2));
    relay.set(LinkFault::None);
    assert!(p.wait(LONG).success(), "{}", p.output());
    assert!(
        two.wait(Duration::from_secs(30)).success(),
        "{}",
        two.output()
    );
    assert!(
        relay.connections() >= 2,
        "the reset tore the connection down"
    );
    let s = read_json(&dir.join("run/summary.json"));
    let g = read_json(&dir.join("run/ground.json"));
    let d2 = g["deputies"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["id"] == 2)
        .expect("the ground heard deputy 2");
    let steps = s["steps"].as_u64().unwrap();
    let joined = agent(&s, 2)["joined_at_s"].as_f64().unwrap() as u64;
    let expected = (joined..steps).filter(|t| t % 10 == 0).count() as u64;
    assert_eq!(d2["telemetry_messages"], expected, "{d2}");
    assert_eq!(d2["missing"], serde_json::json!([]), "{d2}");
    assert_eq!(d2["records"]["abandoned"], 0, "{d2}");
    // Both ends saw the link go lost, both times, and come back.
    let rec = read_json(&dir.join("agent-2.json"));
    let ground_view = s["links"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["seen_by"] == "ground" && l["peer"] == serde_json::json!({ "deputy": 2 }))
        .expect("the station's record of deputy 2's link");
    let tr = ground_view["transitions"].as_array().unwrap();
    let causes: Vec<(&str, &str)> = tr
        .iter()
        .filter(|t| t["to"] == "lost")
        .map(|t| {
            (
                t["to"].as_str().unwrap(),
                t["cause"]["kind"].as_str().unwrap(),
            )
        })
        .collect();
    // The black hole by silence; the reset at once, by the closed connection.
    assert_eq!(
        causes[..2],
        [("lost", "silent"), ("lost", "disconnected")],
        "{ground_view}"
    );
    let seen = link_record(&rec["links"], 2, None);
    let losses = seen["transitions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["to"] == "lost")
        .count();
    assert!(losses >= 2, "deputy 2's view of its ground link: {seen}");
    // Lost for longer than agents.ground_lost_park_s (100 s of mission
    // time, half a second here) each time: it parked, and left the parking
    // orbit when the link was back.
    let parks = rec["ground_parks"].as_array().unwrap();
    assert!(parks.len() >= 2, "{rec}");
    for p in parks {
        let (from, to) = (p["from_t_s"].as_f64().unwrap(), p["to_t_s"].as_f64());
        assert!(to.is_some_and(|to| to > from), "a park never left: {p}");
    }
    // Deputy 1's ground link was never lost: it never parked.
    assert!(s["rta"][0].get("ground_parks").is_none(), "{}", s["rta"][0]);
    let out = two.output();
    let exit = out
        .lines()
        .rev()
        .find(|l| l.contains("deputy stopped"))
        .unwrap_or_else(|| panic!("no exit log:\n{out}"));
    assert!(exit.contains("records_unacknowledged=0"), "{exit}");
    assert!(exit.contains("records_dropped=0"), "{exit}");
}

#[test]
fn a_fault_plan_is_injected_on_the_real_links_and_processes_and_recorded() {
    // The scenario's [[faults]]: a crosslink black-holed, a ground link
    // reset, a deputy paused, another restarted. Each is applied on mission
    // time, lifted after its duration, and recorded; every end sees what
    // it should; nothing unsafe happens; the planned restart is no failure.
    let dir = test_dir("fault-plan");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 3000.0\nend_on_coverage = false\nstatus_period_s = 10.0\n\
         [clock]\nmode = \"realtime\"\nfactor = 200.0\n\
         [agents]\nground_lost_park_s = 1e9\n\
         [[faults]]\ntarget = \"crosslink:1-2\"\nkind = \"black-hole\"\nat_s = 300.0\nfor_s = 600.0\n\
         [[faults]]\ntarget = \"ground:3\"\nkind = \"reset\"\nat_s = 600.0\nfor_s = 600.0\n\
         [[faults]]\ntarget = \"deputy:2\"\nkind = \"stop\"\nat_s = 1400.0\nfor_s = 600.0\n\
         [[faults]]\ntarget = \"deputy:3\"\nkind = \"restart\"\nat_s = 2200.0\nfor_s = 100.0\n",
    );
    let mut p = up("fault-plan", &dir, &["--scenario", sc.to_str().unwrap()]);
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["hard_violations"], 0);
    assert_eq!(s["ok"], true);
    let faults = s["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 4, "{faults:?}");
    for f in faults {
        assert!(f["note"].is_null(), "{f}");
        let (at, from, to) = (
            f["planned_at_s"].as_f64().unwrap(),
            f["started_t_s"].as_f64().unwrap(),
            f["ended_t_s"].as_f64().expect("lifted"),
        );
        // Applied at the first progress report at or after it (10 s).
        assert!(from >= at && from <= at + 10.0, "{f}");
        assert!(to > from, "{f}");
    }
    // The black-holed crosslink went lost at both ends, by silence.
    for (id, peer) in [(1, 2), (2, 1)] {
        let l = link_record(&s["links"], id, Some(peer));
        assert!(
            l["transitions"]
                .as_array()
                .unwrap()
                .iter()
                .any(|t| t["to"] == "lost" && t["cause"]["kind"] == "silent"),
            "{l}"
        );
    }
    // The reset ground link was lost at once (closed), at the station too.
    let g3 = s["links"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["seen_by"] == "ground" && l["peer"] == serde_json::json!({ "deputy": 3 }))
        .unwrap();
    assert!(
        g3["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["to"] == "lost" && t["cause"]["kind"] == "disconnected"),
        "{g3}"
    );
    // The paused deputy was zeroed by the server meanwhile, and went on.
    assert!(agent(&s, 2)["zeroed_ticks"].as_u64().unwrap() > 0);
    // The restarted deputy rejoined and finished the mission.
    let rec = agent_process(&s, 3);
    assert_eq!(rec["planned_exit"], true, "{rec}");
    assert_eq!(rec["outcome"]["kind"], "exited", "{rec}");
    assert_eq!(agent(&s, 3)["status"], "live");
}

#[test]
fn halo_fault_cuts_a_link_of_a_running_mission_and_refuses_what_is_not_there() {
    let dir = test_dir("halo-fault");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 2400.0\nend_on_coverage = false\nstatus_period_s = 10.0\n[agents]\ncount = 2\n\
         [clock]\nmode = \"realtime\"\nfactor = 200.0\n",
    );
    let mut p = up(
        "halo-fault",
        &dir,
        &["--scenario", sc.to_str().unwrap(), "--faults"],
    );
    wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/agent-2.log"),
        "link nominal deputy=2 link=deputy 1",
        Duration::from_secs(30),
    );
    let run_dir = dir.join("run");
    let run = run_dir.to_str().unwrap();
    let (ok, out) = crate::harness::run(
        &dir,
        "fault-ok",
        &[
            "fault",
            "--run",
            run,
            "crosslink:1-2",
            "black-hole",
            "--for",
            "800",
            "--json",
        ],
    );
    assert!(ok, "{out}");
    assert_eq!(last_json(&out)["ok"], true, "{out}");
    let (ok, out) = crate::harness::run(
        &dir,
        "fault-none",
        &["fault", "--run", run, "crosslink:1-3", "reset"],
    );
    assert!(!ok, "{out}");
    assert!(
        out.contains("no such link in this mission: crosslink:1-3"),
        "{out}"
    );
    refused(
        &dir,
        "fault-bad",
        &["fault", "--run", run, "deputy:1", "black-hole"],
        "needs a link target",
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    let faults = s["faults"].as_array().unwrap();
    let cut = faults
        .iter()
        .find(|f| f["target"] == "crosslink:1-2")
        .expect("recorded");
    assert_eq!(cut["source"], "operator");
    // Lifted after its 800 mission seconds: 4 s of wall time at ×200 (or
    // sooner in mission time, if the run fell behind its clock).
    let lasted = cut["ended_unix_s"].as_f64().unwrap() - cut["started_unix_s"].as_f64().unwrap();
    assert!((3.7..6.0).contains(&lasted), "{cut}");
    let l = link_record(&s["links"], 1, Some(2));
    assert!(
        l["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t["to"] == "lost"),
        "{l}"
    );
    // The control socket is gone with the mission.
    assert!(!run_dir.join("control.sock").exists());
}

#[test]
fn commands_survive_lost_answers_and_a_station_restart_applied_once_and_the_station_resyncs() {
    // The station is restarted while the operator's command to deputy 2 is
    // on its way (the operator asks again, same request id, of the new
    // station); later deputy 1's ground link is black-holed with a command
    // to it in flight (the station resends it every second; the held copies
    // all arrive when the link heals). Each is applied exactly once and
    // the operator gets its outcome; the new station rebuilt its fleet
    // state from snapshots, and asked deputy 1 again when its link was back.
    let dir = test_dir("command-retry");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 3000.0\nend_on_coverage = false\nstatus_period_s = 10.0\n\
         [clock]\nmode = \"realtime\"\nfactor = 200.0\n\
         [agents]\ncount = 2\nground_lost_park_s = 1e9\n\
         [[faults]]\ntarget = \"ground\"\nkind = \"restart\"\nat_s = 300.0\nfor_s = 200.0\n\
         [[faults]]\ntarget = \"ground:1\"\nkind = \"black-hole\"\nat_s = 1200.0\nfor_s = 600.0\n\
         [[commands]]\nat_s = 350.0\ndeputy = 2\ntimeout_s = 20.0\n\
         command = { rta-set-enabled = { constraint = \"sun_keep_out\", enabled = false } }\n\
         [[commands]]\nat_s = 1300.0\ndeputy = 1\ntimeout_s = 20.0\n\
         command = { rta-set-enabled = { constraint = \"sun_keep_out\", enabled = false } }\n",
    );
    let mut p = up("command-retry", &dir, &["--scenario", sc.to_str().unwrap()]);
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["hard_violations"], 0);
    let planned = s["commands"].as_array().unwrap();
    assert_eq!(planned.len(), 2, "{planned:?}");
    for c in planned {
        assert_eq!(c["status"], "applied", "{c}");
        let (id, request) = (
            c["deputy"].as_u64().unwrap(),
            c["request"].as_u64().unwrap(),
        );
        let log = read_json(&dir.join(format!("run/agent-{id}.json")));
        let acted: Vec<&Value> = log["commands"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|e| e["request"].as_u64() == Some(request))
            .collect();
        assert_eq!(
            acted.len(),
            1,
            "deputy {id} acted on it {} times: {log}",
            acted.len()
        );
        assert_eq!(acted[0]["status"], "applied");
        if id == 1 {
            // The resends held by the black hole arrived too, unapplied.
            assert!(acted[0]["repeats"].as_u64().unwrap() >= 1, "{}", acted[0]);
        }
    }
    // The station that ran to the end (the restarted one) rebuilt its view
    // from snapshots, and resent the command to deputy 1.
    let g = read_json(&dir.join("run/ground.json"));
    let deps = g["deputies"].as_array().unwrap();
    let causes = |id: u64| -> Vec<String> {
        deps.iter().find(|d| d["id"] == id).unwrap()["snapshots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["cause"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(causes(2), ["first heard"], "{g}");
    assert_eq!(causes(1), ["first heard", "link back"], "{g}");
    for d in deps {
        assert!(d["rta"]["constraints"].as_array().is_some(), "{d}");
    }
    let to_1 = g["commands"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["deputy"] == 1)
        .unwrap();
    assert_eq!(to_1["status"], "applied", "{to_1}");
    assert!(to_1["sends"].as_u64().unwrap() >= 2, "{to_1}");
}
