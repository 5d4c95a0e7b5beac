//! `halo eval` counts the crash kinds apart: entries into the 15 m crash
//! radius and collisions, which add up to its `crashes`.

use halo_learn::eval::{episode, Task};
use halo_proto::ControllerKind;
use halo_world::scenario::{AdversarialTarget, Scenario};

#[test]
fn an_episode_counts_crash_radius_entries_and_collisions_apart() {
    let mut base = Scenario::default();
    // Full thrust at the chief, nothing to stop it.
    base.agents.controller = ControllerKind::Adversarial;
    base.agents.adversarial_target = AdversarialTarget::Chief;
    base.rta.set = "off".into();
    base.mission.max_time_s = 600.0;
    let sc = Task::Inspection.scenario(&base, 7, None, None);
    let o = episode(&sc, None).unwrap();
    assert!(o.crash_radius_entries >= 1, "{o:?}");
    assert!(o.collisions >= 1, "{o:?}");
    assert_eq!(o.crashes, o.crash_radius_entries + o.collisions, "{o:?}");
    assert!(!o.success, "{o:?}");

    // A safe flight (the RTA on) has neither.
    base.rta.set = "multi".into();
    let o = episode(&Task::Inspection.scenario(&base, 7, None, None), None).unwrap();
    assert_eq!(
        (o.crashes, o.crash_radius_entries, o.collisions),
        (0, 0, 0),
        "{o:?}"
    );
}
