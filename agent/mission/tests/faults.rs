//! The in-process mission's fault hook: every message can be dropped,
//! delayed or replaced, deputies killed and restarted, and a mission with
//! no faults is the plain mission bit for bit.

use halo_mission::{fly, Faults, Mission};
use halo_proto::sim::DeputyLink;
use halo_proto::{ControllerKind, DeputyId};
use halo_world::world::EventKind;
use halo_world::Scenario;

/// A short baseline mission of `agents` deputies.
fn scenario(agents: u32, max_time_s: f64) -> Scenario {
    let mut sc = Scenario::default();
    sc.agents.count = agents;
    sc.agents.controller = ControllerKind::Baseline;
    sc.mission.max_time_s = max_time_s;
    sc.mission.end_on_coverage = false;
    sc
}

#[test]
fn no_faults_is_the_plain_mission_bit_for_bit() {
    let sc = scenario(3, 600.0);
    let plain = fly(&sc).unwrap();
    let mut faults = Faults::new();
    let hooked = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(&mut faults)
        .run()
        .unwrap();
    assert_eq!(plain.agents, hooked.agents);
    assert_eq!((faults.dropped, faults.delayed), (0, 0));
}

#[test]
fn a_cut_radio_leaves_peers_unheard_and_a_slow_one_makes_messages_late() {
    let sc = scenario(3, 400.0);
    // Every crosslink cut for the whole mission: no peer is ever heard.
    let mut faults = Faults::new().cut_fleet(None, None, 0..u64::MAX);
    let mut m = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(&mut faults);
    while !m.done() {
        m.step().unwrap();
    }
    for (id, fsw) in &m.crew {
        for peer in (1..=3).map(DeputyId).filter(|p| p != id) {
            assert_eq!(fsw.knowledge.last_heard(peer), None, "{id} heard {peer}");
        }
    }
    drop(m);
    assert!(faults.dropped > 0);
    // Deputy 1's messages arrive 200 ticks late, after their 100-tick schedule.
    let mut faults = Faults::new().delay_fleet(Some(DeputyId(1)), None, 0..u64::MAX, 200);
    let mut m = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(&mut faults);
    while !m.done() {
        m.step().unwrap();
    }
    let late: u64 = m.crew.values().map(|f| f.knowledge.late_messages).sum();
    assert!(late > 0);
    assert!(m.crew[&DeputyId(2)]
        .knowledge
        .last_heard(DeputyId(1))
        .is_some());
    assert!(m.crew[&DeputyId(2)]
        .knowledge
        .last_heard(DeputyId(3))
        .is_some());
}

#[test]
fn a_stuck_thruster_fires_whatever_is_commanded() {
    let mut sc = scenario(1, 300.0);
    sc.agents.controller = ControllerKind::None;
    sc.rta.set = "off".into();
    let run = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(Faults::new().stuck_thrust(DeputyId(1), 0..100, [0.1, 0.0, 0.0]))
        .run()
        .unwrap();
    // Δv = Σ‖u‖₁·dt/m over the 100 stuck ticks.
    let dv = run.agents[0].delta_v_mps;
    assert!((dv - 0.1 * 100.0 / 12.0).abs() < 1e-12, "{dv}");
}

#[test]
fn a_killed_deputy_drifts_lost_and_a_restarted_one_takes_its_spacecraft_back() {
    let sc = scenario(2, 300.0);
    let mut m = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(Faults::new().kill(DeputyId(2), 50).start(DeputyId(2), 120));
    while m.world().tick < 100 {
        m.step().unwrap();
    }
    let d2 = m.world().deputy(DeputyId(2)).unwrap();
    assert_eq!((d2.link, d2.lost_at_s), (DeputyLink::Lost, Some(50.0)));
    assert!(!m.crew.contains_key(&DeputyId(2)));
    // Still on the others' plant sensors while lost.
    assert!(m.world().live_ids() == vec![DeputyId(1)]);
    let run = m.run().unwrap();
    let events: Vec<_> = run.agents.iter().map(|a| (a.id, a.status)).collect();
    assert_eq!(events, [(1, DeputyLink::Live), (2, DeputyLink::Live)]);
    assert_eq!(run.agents[1].late_ticks, 0);
    assert_eq!(run.rta.len(), 2);
}

#[test]
fn the_mission_ends_when_every_deputy_is_gone() {
    let sc = scenario(2, 600.0);
    let mut m = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(Faults::new().kill(DeputyId(1), 10).kill(DeputyId(2), 20));
    while !m.done() {
        m.step().unwrap();
    }
    assert_eq!(m.world().tick, 20);
    let world_events: Vec<EventKind> = m.world().events.iter().map(|e| e.kind.clone()).collect();
    assert_eq!(
        world_events
            .iter()
            .filter(|k| **k == EventKind::Lost)
            .count(),
        2
    );
    let run = m.finish();
    assert_eq!(run.end_reason, Some(halo_proto::sim::EndReason::NoDeputies));
}

#[test]
fn delayed_sensor_readings_are_flown_late_and_their_commands_counted_stale() {
    let sc = scenario(1, 200.0);
    let run = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(Faults::new().delay_sensors(DeputyId(1), 10..20, 3))
        .run()
        .unwrap();
    assert_eq!(run.stale_commands, 10);
    // Three ticks got no fresh reading (the delayed ones had not arrived yet).
    assert_eq!(run.agents[0].late_ticks, 3);
}

#[test]
fn only_peers_advertising_a_deputy_barrier_count_as_cooperating() {
    // A mixed fleet: deputy 2 flies without an RTA; 1 and 3 fly `multi`.
    let sc = scenario(3, 600.0);
    let mut off = sc.clone();
    off.rta.set = "off".into();
    let run = Mission::new(&sc, |id| {
        let s = if id == DeputyId(2) { &off } else { &sc };
        halo_flight::software::FlightSoftware::new(id, ControllerKind::Baseline, s)
    })
    .unwrap()
    .run()
    .unwrap();
    let by_id = |i: usize| &run.rta[i - 1];
    for (me, other) in [(1, 3), (3, 1)] {
        let st = by_id(me);
        assert_eq!(
            st.cooperative_ticks.get(&2).copied().unwrap_or(0),
            0,
            "deputy {me} treated the RTA-less deputy 2 as cooperating: {st:?}"
        );
        assert!(
            st.non_cooperative_ticks.get(&2).copied().unwrap_or(0) > 500,
            "deputy {me} never sensed deputy 2: {st:?}"
        );
        // The other `multi` deputy cooperates once its first fleet messages arrive.
        assert!(
            st.cooperative_ticks.get(&other).copied().unwrap_or(0) >= 400,
            "deputy {me} never cooperated with {other}: {st:?}"
        );
    }
}

/// Deputy 1 flies at the chief from 150 m along-track, already closing at
/// 0.5 m/s, with the thruster that brakes that approach, +y, failed off
/// (its flight software not told); `sigma_v`: velocity noise (position
/// noise 50× it, so 1 m at the realistic 2 cm/s).
fn dead_brake(
    sigma_v: f64,
) -> (
    halo_mission::InProcessRun,
    Vec<String>,
    halo_rta::FailedThrust,
) {
    let mut sc = scenario(1, 600.0);
    sc.agents.controller = ControllerKind::Adversarial;
    sc.initial.deputy = vec![halo_world::scenario::InitialDeputy {
        id: 1,
        state: [0.0, 150.0, 0.0, 0.0, -0.5, 0.0],
    }];
    sc.sensors.velocity_sigma_mps = sigma_v;
    sc.sensors.position_sigma_m = 50.0 * sigma_v;
    let mut m = Mission::with_nets(&sc, None)
        .unwrap()
        .with_hook(Faults::new().dead_thrust(DeputyId(1), 1, true, 0..u64::MAX));
    while !m.done() {
        m.step().unwrap();
    }
    let fsw = &m.crew[&DeputyId(1)];
    let found = fsw.stats.failed_thrust.clone();
    let known = fsw
        .rta()
        .map(|r| r.model().failed_thrust)
        .unwrap_or_default();
    (m.finish(), found, known)
}

#[test]
fn a_thruster_failed_off_is_found_and_the_rta_flies_on_the_others() {
    // Told nothing, the RTA brakes with +y to the last and hits the chief
    // (3.2 m from its centre, exact sensors); once the fault detection finds +y dead,
    // the box shuts it and the barriers count only what is left.
    for sigma_v in [0.0, 0.02] {
        let (run, found, known) = dead_brake(sigma_v);
        assert_eq!(found, vec!["+y".to_string()], "σ_v {sigma_v}");
        assert_eq!(known.names(), vec!["+y"]);
        // Judged on the truth: no collision, the crash radius kept.
        let b = &run.breaches;
        assert_eq!((b.hard(), b.keep_out), (0, 0), "σ_v {sigma_v}: {b:?}");
        assert!(
            run.agents[0].min_chief_distance_m > 15.0,
            "σ_v {sigma_v}: {:?}",
            run.agents[0]
        );
    }
}
