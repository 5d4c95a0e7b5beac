//! Interrupts, garbage on the wire, and the realtime clock.

use crate::harness::*;
use halo_link::{self as link, Role};
use halo_proto::actuator::ActuatorCommand;
use halo_proto::sensors::Sensors;
use halo_proto::{decode, encode, DeputyId, Keys};
use std::time::Duration;

#[test]
fn sigint_stops_the_mission_cleanly_with_a_summary() {
    let dir = test_dir("sigint");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 1000000.0\nend_on_coverage = false\n",
    );
    let mut p = up("sigint", &dir, &["--scenario", sc.to_str().unwrap()]);
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=3",
        Duration::from_secs(60),
    );
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    let st = p.wait(Duration::from_secs(60));
    assert!(st.success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["end_reason"], "stopped");
    assert!(s["steps"].as_u64().unwrap() > 0);
    assert_eq!(s["ok"], true);
    for a in s["agents"].as_array().unwrap() {
        assert_eq!(a["status"], "live");
    }
}

#[test]
fn malformed_messages_are_counted_and_never_fatal() {
    let dir = test_dir("malformed");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 4000.0\nend_on_coverage = false\n",
    );
    let mut p = up("malformed", &dir, &["--scenario", sc.to_str().unwrap()]);
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=3",
        Duration::from_secs(60),
    );
    let net = net_of(&procs);
    let rt = runtime();
    rt.block_on(async {
        let keys = Keys::new(&net.mission).unwrap();
        let s = link::open(
            "test",
            Role::Client,
            &net.plant,
            &net,
            Duration::from_secs(10),
        )
        .await
        .unwrap();
        let d1 = DeputyId(1);
        // Random bytes, a future protocol version, and a truncated message.
        let mut future = encode(&ActuatorCommand::new(d1, 0, [1.0; 3], [0.0; 3])).unwrap();
        future[2] = 0xEE;
        let truncated = future[..future.len() - 3].to_vec();
        for bytes in [vec![0xde, 0xad, 0xbe, 0xef], future.clone(), truncated] {
            s.put(keys.actuator(d1), bytes).await.unwrap();
        }
        // Garbage to a deputy's sensors and to the end-of-mission topic.
        s.put(keys.sensors(d1), vec![b'H', b'L', 1, 0, 1, 0xff, 0xff])
            .await
            .unwrap();
        s.put(keys.sim_end(), vec![0u8; 3]).await.unwrap();
        s.close().await.unwrap();
    });
    let st = p.wait(LONG);
    assert!(st.success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["steps"], 4000, "the mission must run to its end");
    assert!(
        s["timing"]["malformed_messages"].as_u64().unwrap() >= 3,
        "{}",
        s["timing"]
    );
    for a in s["agents"].as_array().unwrap() {
        assert_eq!(a["commands_received"], 4000, "{a}");
    }
    let log = std::fs::read_to_string(dir.join("run/logs/agent-1.log")).unwrap();
    assert!(
        log.contains("dropped malformed message"),
        "agent 1 did not report the garbage"
    );
    assert!(
        log.contains("protocol version mismatch")
            || std::fs::read_to_string(dir.join("run/logs/dynamics.log"))
                .unwrap()
                .contains("protocol version mismatch")
    );
}

#[test]
fn realtime_clock_paces_the_mission() {
    // ×100 (10 ms a tick): enough slack that a loaded 2-core machine
    // running the other tests still answers nearly every tick.
    let dir = test_dir("realtime");
    let mut p = up(
        "realtime",
        &dir,
        &[
            "--clock",
            "realtime:100",
            "--max-time",
            "400",
            "--agents",
            "2",
        ],
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    assert_eq!(s["clock"], "realtime:100");
    assert_eq!(s["steps"], 400);
    let loop_wall = s["timing"]["loop_wall_time_s"].as_f64().unwrap();
    assert!(
        loop_wall >= 3.9,
        "400 s at ×100 must take ≥ 4 s of wall time, took {loop_wall}"
    );
    for a in s["agents"].as_array().unwrap() {
        assert!(a["commands_received"].as_u64().unwrap() >= 360, "{a}");
    }
}

#[test]
fn a_hung_deputy_is_zeroed_after_the_hold_not_flown_open_loop() {
    // Real time ×400: SIGSTOP deputy 2 for 1 s of wall time (≈ 400 ticks,
    // far inside the 10 s lease). Its last command is held for
    // `clock.hold_ticks` = 1 tick, then it flies zero thrust.
    let dir = test_dir("sigstop");
    let mut p = up(
        "sigstop",
        &dir,
        &[
            "--clock",
            "realtime:400",
            "--max-time",
            "3000",
            "--agents",
            "2",
            "--controller",
            "baseline",
        ],
    );
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=2",
        Duration::from_secs(60),
    );
    std::thread::sleep(Duration::from_millis(500));
    let victim = agent_pid(&procs, 2);
    // SAFETY: kill(2) on a pid our own launcher started.
    assert_eq!(unsafe { libc::kill(victim, libc::SIGSTOP) }, 0);
    std::thread::sleep(Duration::from_secs(1));
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(victim, libc::SIGCONT) }, 0);
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    let a = agent(&s, 2);
    let n = |k: &str| a[k].as_u64().unwrap_or_else(|| panic!("{k} missing: {a}"));
    let (late, held, zeroed) = (n("late_ticks"), n("held_ticks"), n("zeroed_ticks"));
    assert_eq!(late, held + zeroed, "{a}");
    // The stop is one long silent stretch (a loaded machine adds short
    // ones of its own: each is held once, whatever their number). The
    // rule under test is per stretch: never more than hold_ticks = 1
    // consecutive ticks on a held command, zero thrust for the rest.
    assert!(n("longest_late_run") >= 100, "the stop was not seen: {a}");
    assert_eq!(n("longest_held_run"), 1, "{a}");
    assert!(zeroed + 1 >= n("longest_late_run"), "{a}");
    // It came back: never lost, and it answered most ticks after the stop.
    // (Its status is the last tick's: at 400× real time a loaded machine
    // can make that one tick late, so "late" is as good as "live" here.)
    assert!(a["lost_at_s"].is_null(), "{a}");
    assert_ne!(a["status"], "lost", "{a}");
    // "Most" against deputy 1, which the same machine load slows alike but
    // nobody stopped: deputy 2 answered at least half as many ticks as
    // deputy 1 outside its stop. (Counting against the ticks instead
    // failed under load: 1450 answered, 1550 late at 400×.)
    let one = agent(&s, 1);
    let answered_1 = one["commands_received"].as_u64().expect("deputy 1 counts");
    let stop = n("longest_late_run");
    assert!(
        2 * n("commands_received") >= answered_1.saturating_sub(stop),
        "{a}\n{one}"
    );
}

#[test]
fn a_rogue_plant_bus_client_is_refused_and_counted() {
    // A client on the plant bus hears deputy 1's sensors and races it with
    // full thrust for the same tick: untagged, and with a made-up tag. The
    // server must refuse and count every one, and deputy 1 must fly
    // exactly as it does with nobody else on the bus (lockstep, one deputy:
    // bit for bit).
    let text = "[mission]\nmax_time_s = 3000.0\nend_on_coverage = false\n[agents]\ncount = 1\n";
    let run = |name: &str, rogue: bool| {
        let dir = test_dir(name);
        let sc = scenario(&dir, text);
        let mut p = up(name, &dir, &["--scenario", sc.to_str().unwrap()]);
        let mut sent = 0u64;
        if rogue {
            let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
            let net = net_of(&procs);
            let rt = runtime();
            sent = rt.block_on(async {
                let keys = Keys::new(&net.mission).unwrap();
                let s = link::open("rogue", Role::Client, &net.plant, &net, Duration::from_secs(10))
                    .await
                    .unwrap();
                let d1 = DeputyId(1);
                let sensors = s.declare_subscriber(keys.sensors(d1)).await.unwrap();
                let end = s.declare_subscriber(keys.sim_end()).await.unwrap();
                let mut sent = 0u64;
                loop {
                    tokio::select! {
                        _ = end.recv_async() => break,
                        m = tokio::time::timeout(Duration::from_secs(60), sensors.recv_async()) => {
                            let Ok(Ok(m)) = m else { break };
                            let Ok(m) = decode::<Sensors>(&m.payload().to_bytes()) else { continue };
                            // Race all but the last 100 ticks, so that every
                            // forged command reaches the server while it still
                            // listens, however late the rogue runs.
                            if m.tick >= 2900 {
                                continue;
                            }
                            let mut c = ActuatorCommand::new(d1, m.tick, [1.0, -1.0, 1.0], [0.0; 3]);
                            if m.tick % 2 == 1 {
                                c.tag = [0x5a; 32];
                            }
                            s.put(keys.actuator(d1), encode(&c).unwrap()).await.unwrap();
                            sent += 1;
                        }
                    }
                }
                s.close().await.unwrap();
                sent
            });
        }
        assert!(p.wait(LONG).success(), "{}", p.output());
        (read_json(&dir.join("run/summary.json")), sent, dir)
    };
    let (clean, _, _) = run("rogue-clean", false);
    let (attacked, sent, dir) = run("rogue", true);
    assert!(sent >= 100, "the rogue raced only {sent} ticks");
    let bus = &attacked["plant_bus"];
    assert_eq!(bus["authenticated"], true, "{bus}");
    assert_eq!(bus["refused_commands"], sent, "{bus}");
    assert_eq!(bus["refused_by_deputy"]["1"], sent, "{bus}");
    assert_eq!(clean["plant_bus"]["refused_commands"], 0);
    let (a, c) = (agent(&attacked, 1), agent(&clean, 1));
    assert_eq!(a["commands_received"], 3000, "{a}");
    assert_eq!(state(&a["final_state"]), state(&c["final_state"]));
    assert_eq!(a["delta_v_mps"], c["delta_v_mps"]);
    let log = std::fs::read_to_string(dir.join("run/logs/dynamics.log")).unwrap();
    assert!(log.contains("refused (not its own process)"), "{log}");
}

#[test]
fn a_fleet_message_on_another_deputys_key_is_dropped_and_counted() {
    // A crosslink peer publishes, on deputy 1's fleet key, messages claiming
    // to come from deputy 2 and advertising a cooperating RTA. Deputies 1
    // and 3 must drop and count every one (deputy 2 ignores its own id).
    use halo_proto::fleet::{FleetMessage, RtaAdvert};
    let dir = test_dir("spoof");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 4000.0\nend_on_coverage = false\n",
    );
    let mut p = up("spoof", &dir, &["--scenario", sc.to_str().unwrap()]);
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=3",
        Duration::from_secs(60),
    );
    let net = net_of(&procs);
    let rt = runtime();
    rt.block_on(async {
        let keys = Keys::new(&net.mission).unwrap();
        // A peer on the crosslinks, connected to every deputy, holding the
        // fleet's crosslink login (a fleet member gone rogue: without the
        // login it cannot connect at all, tests/e2e/security.rs).
        let peers = crosslinks(&procs);
        let fleet = procs["auth"]
            .as_str()
            .map(|d| std::path::PathBuf::from(d).join("fleet"));
        assert!(fleet.is_some(), "the run is secured by default: {procs}");
        let cfg =
            link::crosslink_config("tcp/127.0.0.1:0", &peers, fleet.as_deref(), &net).unwrap();
        let s = zenoh::open(cfg).await.unwrap();
        // Let the deputies' fleet subscriptions reach the spoofer.
        tokio::time::sleep(Duration::from_millis(300)).await;
        for tick in 0..5 {
            let m = FleetMessage {
                from: DeputyId(2),
                tick,
                intent: None,
                seen_points: Vec::new(),
                rta: Some(RtaAdvert {
                    set: "multi".into(),
                    deputy_barrier: true,
                    fuel_latched: false,
                    fallback: false,
                }),
            };
            s.put(keys.fleet(DeputyId(1)), encode(&m).unwrap())
                .await
                .unwrap();
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
        s.close().await.unwrap();
    });
    assert!(p.wait(LONG).success(), "{}", p.output());
    for id in [1, 3] {
        let log = std::fs::read_to_string(dir.join(format!("run/logs/agent-{id}.log"))).unwrap();
        assert!(
            log.contains("fleet message claims another sender than its key"),
            "deputy {id}: {log}"
        );
        assert!(
            log.contains("spoofed_fleet_messages=5"),
            "deputy {id}: {log}"
        );
    }
}

#[test]
fn deputies_stop_with_a_reason_when_the_dynamics_server_hangs() {
    // SIGSTOP the dynamics server: its connections stay up (no lease
    // expires while the test runs), it just goes silent. Each deputy
    // commands nothing meanwhile and, after `agents.plant_lost_exit_s`,
    // stops with exit status 3 and the reason in its log.
    let dir = test_dir("plant-lost");
    let sc = scenario(
        &dir,
        "[mission]\nmax_time_s = 1000000.0\nend_on_coverage = false\n[agents]\nplant_lost_exit_s = 2.0\n",
    );
    let mut p = up(
        "plant-lost",
        &dir,
        &["--scenario", sc.to_str().unwrap(), "--agents", "2"],
    );
    let procs = wait_json(&dir.join("run/processes.json"), Duration::from_secs(60));
    wait_for_log(
        &dir.join("run/logs/dynamics.log"),
        "deputy joined deputy=2",
        Duration::from_secs(60),
    );
    std::thread::sleep(Duration::from_millis(500));
    // A deputy started by hand with a mistyped --mission hears nothing on
    // the live plant bus, and says so instead of waiting for ever.
    let plant = procs["plant"].as_str().expect("plant endpoint").to_string();
    let mut stray = Proc::spawn(
        "stray agent",
        &[
            "agent",
            "--id",
            "7",
            "--mission",
            "no-such-mission",
            "--plant",
            &plant,
            "--set",
            "agents.plant_lost_exit_s=2",
        ],
        None,
        &dir.join("stray.out"),
    );
    let st = stray.wait(Duration::from_secs(60));
    assert_eq!(st.code(), Some(3), "{}", stray.output());
    assert!(
        stray
            .output()
            .contains("never heard mission `no-such-mission`"),
        "{}",
        stray.output()
    );
    let server = pid_of(&procs, "dynamics");
    let stopped = std::time::Instant::now();
    // SAFETY: kill(2) on a pid our own launcher started.
    assert_eq!(unsafe { libc::kill(server, libc::SIGSTOP) }, 0);
    for id in [1, 2] {
        let log = dir.join(format!("run/logs/agent-{id}.log"));
        wait_for_log(&log, "no sensor data for", Duration::from_secs(30));
    }
    let waited = stopped.elapsed();
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(server, libc::SIGCONT) }, 0);
    assert!(waited >= Duration::from_secs(2), "stopped after {waited:?}");
    // SAFETY: kill(2) on our own child: stop the (now deputy-less) mission.
    assert_eq!(unsafe { libc::kill(p.pid() as i32, libc::SIGINT) }, 0);
    let st = p.wait(Duration::from_secs(60));
    assert!(
        !st.success(),
        "deputies that stopped must fail the run: {}",
        p.output()
    );
    let s = read_json(&dir.join("run/summary.json"));
    for id in [1, 2] {
        let a = agent_process(&s, id);
        assert_eq!(a["outcome"]["kind"], "exited", "{a}");
        assert_eq!(a["outcome"]["code"], 3, "{a}");
        let log = std::fs::read_to_string(dir.join(format!("run/logs/agent-{id}.log"))).unwrap();
        assert!(
            log.contains("the dynamics server is gone, hung or cut off; stopping"),
            "{log}"
        );
    }
}

#[test]
fn a_dynamics_server_no_deputy_joins_refuses_the_empty_run() {
    let dir = test_dir("no-deputy");
    let mission = format!("t-no-deputy-{}", std::process::id());
    refused(
        &dir,
        "dynamics alone",
        &[
            "dynamics",
            "--mission",
            &mission,
            "--plant",
            "tcp/127.0.0.1:0",
            "--set",
            "clock.join_timeout_s=1",
        ],
        &format!("no deputy joined mission `{mission}`"),
    );
}

#[test]
fn a_deputy_with_an_unreachable_radio_keeps_and_counts_what_it_could_not_send() {
    // Deputy 2, started by hand with a radio endpoint nobody listens on,
    // flies on the plant bus alone; its telemetry waits on board (a small
    // buffer: the oldest records are dropped) for a ground that never
    // comes, and its exit log says how many records the ground never
    // acknowledged and how many were dropped (it once said
    // radio_dropped=0 and nothing else).
    let dir = test_dir("no-radio");
    let (mut p, procs, keys) = up_leaving_room(
        "no-radio",
        &dir,
        "[mission]\nmax_time_s = 3000.0\nend_on_coverage = false\n[agents]\ncount = 2\n[links]\nbuffer_records = 20\n",
        1,
        2,
    );
    // A closed port on loopback: connections are refused at once.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let dead = format!("tcp/127.0.0.1:{}", listener.local_addr().unwrap().port());
    drop(listener);
    let mut lone = hand_started_agent(
        &dir,
        &procs,
        2,
        &keys,
        HandStart {
            radio: Some(&dead),
            ..Default::default()
        },
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    assert!(
        lone.wait(Duration::from_secs(30)).success(),
        "{}",
        lone.output()
    );
    let out = lone.output();
    assert!(out.contains("mission ended"), "{out}");
    let field = |name: &str| {
        out.lines()
            .rev()
            .find(|l| l.contains("deputy stopped"))
            .and_then(|l| l.split(&format!("{name}=")).nth(1))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or_else(|| panic!("no {name} in the exit log:\n{out}"))
    };
    // 3000 s at one telemetry record per 10 s, after joining: kept on
    // board, the newest 20 (links.buffer_records), the older ones dropped;
    // none acknowledged, and all of it said.
    let (numbered, unacked) = (field("records"), field("records_unacknowledged"));
    assert!(numbered >= 100, "{numbered} records\n{out}");
    assert_eq!(unacked, 20, "{out}");
    assert_eq!(field("records_dropped"), numbered - 20, "{out}");
    assert!(out.contains("keeping records on board"), "{out}");
    assert!(out.contains("never acknowledged by the ground"), "{out}");
}

#[test]
fn a_deputy_flying_another_scenario_is_refused_with_the_fields_that_differ() {
    // Deputy 2 is started by hand with the run's scenario but another seed
    // and another position noise: the dynamics server refuses it at join,
    // naming both fields; it exits non-zero; the mission flies on with
    // deputy 1 and records the refusal.
    let dir = test_dir("mismatch");
    let (mut p, procs, keys) = up_leaving_room(
        "mismatch",
        &dir,
        "[mission]\nmax_time_s = 3000.0\nend_on_coverage = false\n[clock]\nmode = \"realtime\"\nfactor = 500.0\n",
        1,
        2,
    );
    let run_sc = std::fs::read_to_string(dir.join("run/scenario.toml")).unwrap();
    let mut other = halo_world::scenario::Scenario::from_toml(&run_sc, "run").unwrap();
    other.mission.seed += 1;
    other.sensors.position_sigma_m = 0.25;
    let other_path = dir.join("other.toml");
    std::fs::write(&other_path, other.to_toml()).unwrap();
    let mut two = hand_started_agent(
        &dir,
        &procs,
        2,
        &keys,
        HandStart {
            scenario: Some(&other_path),
            ..Default::default()
        },
    );
    let st = two.wait(Duration::from_secs(30));
    let out = two.output();
    assert!(!st.success(), "{out}");
    assert!(
        out.contains("the dynamics server refused deputy 2"),
        "{out}"
    );
    assert!(out.contains("2 field(s) differ"), "{out}");
    assert!(out.contains("mission.seed: deputy "), "{out}");
    assert!(
        out.contains("sensors.position_sigma_m: deputy 0.25"),
        "{out}"
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    let refused = &s["plant_bus"]["refused_joins"];
    assert_eq!(refused[0]["deputy"], 2, "{refused}");
    assert_eq!(refused[0]["differences"].as_array().unwrap().len(), 2);
    // Deputy 2 never flew.
    assert!(s["agents"].as_array().unwrap().iter().all(|a| a["id"] != 2));
}

#[test]
fn a_restarted_dynamics_server_resumes_its_world_and_flies_on_as_if_it_never_stopped() {
    // Lockstep: the server is killed mid-mission (its half-served tick torn
    // off the journal) and started again; it replays the journal, waits for
    // the deputies to be back, serves the torn tick again (each deputy
    // answers it with the command it already sent) and flies on. The end
    // is the in-process mission's, to the bit.
    let dir = test_dir("dyn-restart");
    let sc_text = "[mission]\nmax_time_s = 600.0\nend_on_coverage = false\nstatus_period_s = 10.0\n\
                   [agents]\ncount = 2\n\
                   [[faults]]\ntarget = \"dynamics\"\nkind = \"restart\"\nat_s = 250.0\nfor_s = 50.0\n";
    let sc_path = scenario(&dir, sc_text);
    let mut p = up(
        "dyn-restart",
        &dir,
        &["--scenario", sc_path.to_str().unwrap()],
    );
    assert!(p.wait(LONG).success(), "{}", p.output());
    let s = read_json(&dir.join("run/summary.json"));
    let f = &s["faults"][0];
    assert!(
        f["note"].is_null() && f["ended_unix_s"].as_f64().is_some(),
        "{f}"
    );
    let log = std::fs::read_to_string(dir.join("run/logs/dynamics.log")).unwrap();
    assert!(
        log.contains("resumed the mission from its journal"),
        "{log}"
    );
    let sc = halo_world::scenario::Scenario::load_with(Some(&sc_path), &[]).unwrap();
    let inproc = halo_mission::fly(&sc).unwrap();
    assert_eq!(s["steps"], inproc.steps);
    assert_eq!(s["agents"], serde_json::to_value(&inproc.agents).unwrap());
    assert_eq!(s["ok"], true, "{s}");
}
