//! Every constraint of the `multi` set (and the fuel limit) changes the
//! command somewhere in a closed loop on the truth model: the collision
//! and passive-safety barriers against an adversary aimed at the chief,
//! the keep-in zone and velocity limits against one flying outward,
//! comm-pointing in a scheduled contact window, and the temperature and
//! battery switches tripping — and releasing — in a hot start and a low
//! battery. No case breaches a hard constraint on the true state.

use halo_flight::software::load_nets;
use halo_mission::Mission;
use halo_proto::ControllerKind;
use halo_rta::sets::CONSTRAINT_NAMES;
use halo_world::scenario::AdversarialTarget;
use halo_world::world::DeputyReport;
use halo_world::Scenario;
use std::collections::{BTreeMap, BTreeSet};

/// Per constraint: ticks it acted (binding at the filtered command, or its
/// backup flying), and whether it released again after acting (some
/// deputy had it act, then a later tick without it).
#[derive(Default, Debug)]
struct Acted {
    ticks: BTreeMap<String, u64>,
    released: BTreeSet<String>,
}

fn fly(sc: &Scenario) -> (Acted, Vec<DeputyReport>) {
    let nets = load_nets(sc.agents.controller, sc).unwrap();
    let mut m = Mission::with_nets(sc, nets.as_ref()).unwrap();
    let mut acted = Acted::default();
    let mut last: BTreeMap<u32, BTreeSet<String>> = BTreeMap::new();
    while !m.done() {
        m.step().unwrap();
        for (id, f) in &m.crew {
            let mut now = BTreeSet::new();
            if let Some(d) = f.last_decision.as_ref().filter(|d| d.intervened) {
                for b in &d.binding {
                    now.insert(b.name.split('(').next().unwrap_or(&b.name).to_string());
                }
                if let Some(fb) = &d.fallback {
                    if fb.starts_with("fuel_limit") {
                        now.insert("fuel_limit".to_string());
                    }
                }
            }
            for n in &now {
                *acted.ticks.entry(n.clone()).or_default() += 1;
            }
            if let Some(before) = last.get(&id.0) {
                acted.released.extend(before.difference(&now).cloned());
            }
            last.insert(id.0, now);
        }
    }
    let run = m.finish();
    assert_eq!(run.breaches.hard(), 0, "{:?}", run.breaches);
    (acted, run.agents)
}

fn scenario(edit: impl FnOnce(&mut Scenario)) -> Scenario {
    let mut sc = Scenario::default();
    sc.mission.max_time_s = 6000.0;
    sc.mission.end_on_coverage = false;
    edit(&mut sc);
    sc
}

/// A scenario shipped in `scenarios/` (what a user runs is what is tested).
fn shipped(name: &str) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_constraint_acts_in_a_closed_loop_and_the_switches_release() {
    let mut all: BTreeSet<String> = BTreeSet::new();
    let mut check = |what: &str, a: &Acted, expect: &[&str]| {
        for e in expect {
            assert!(
                a.ticks.get(*e).copied().unwrap_or(0) > 0,
                "{what}: {e} never acted: {a:?}"
            );
        }
        all.extend(a.ticks.keys().cloned());
    };
    let adversary = |t| {
        scenario(|sc| {
            sc.agents.controller = ControllerKind::Adversarial;
            sc.agents.adversarial_target = t;
        })
    };
    let (a, _) = fly(&adversary(AdversarialTarget::Chief));
    check(
        "adversary at the chief",
        &a,
        &[
            "chief_collision",
            "deputy_collision",
            "passively_safe",
            "passively_safe_peer",
            "speed_limit",
            "sun_keep_out",
            "attitude_sun_exclusion",
        ],
    );
    // Held on the chief's barrier the adversary no longer spends its budget
    // (the braking root is smoothed there; it chattered): on a 4 m/s
    // budget the fuel limit latches and parks it.
    let (a, _) = fly(&scenario(|sc| {
        sc.agents.controller = ControllerKind::Adversarial;
        sc.agents.adversarial_target = AdversarialTarget::Chief;
        sc.rta.fuel_budget_mps = 4.0;
    }));
    check("adversary at the chief, 4 m/s budget", &a, &["fuel_limit"]);
    let (a, _) = fly(&adversary(AdversarialTarget::Outward));
    check(
        "adversary outward",
        &a,
        &["keep_in_zone", "velocity_x", "velocity_y", "velocity_z"],
    );

    // A ground-contact window from t = 500 s for 600 s; a battery allowed no
    // lower than 78 % (it starts at 80 %); and the body-rate limit.
    let (a, agents) = fly(&shipped("contact-and-low-battery.toml"));
    check(
        "contact window, low battery",
        &a,
        &["comm_pointing", "battery", "angular_velocity"],
    );
    assert!(
        a.released.contains("battery"),
        "the battery switch never released: {a:?}"
    );
    assert!(
        a.released.contains("comm_pointing"),
        "the window never closed: {a:?}"
    );
    for d in &agents {
        assert!(
            d.min_battery_fraction >= 0.78,
            "deputy {} ran its battery to {}",
            d.id,
            d.min_battery_fraction
        );
    }

    // A hot start: the camera face at 329 K against the 330 K limit.
    let (a, agents) = fly(&shipped("hot-camera.toml"));
    check("hot start", &a, &["temperature"]);
    assert!(
        a.released.contains("temperature"),
        "the temperature switch never released: {a:?}"
    );
    for d in &agents {
        assert!(
            d.max_temperature_k <= 330.0,
            "deputy {} reached {} K",
            d.id,
            d.max_temperature_k
        );
    }

    for c in CONSTRAINT_NAMES.iter().chain(&["fuel_limit"]) {
        assert!(
            all.contains(*c),
            "{c} acted in no closed-loop case: {all:?}"
        );
    }
}
