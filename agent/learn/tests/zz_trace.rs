// SCRATCH (untracked): trace a crash mission.
use halo_flight::policy::planner::Nets;
use halo_flight::policy::{Policy, PolicySet};
use halo_learn::Task;
use halo_mission::Mission;
use halo_proto::ControllerKind;
use halo_world::scenario::Scenario;

#[test]
fn trace() {
    let dir = std::env::var("POL").unwrap();
    let seed: u64 = std::env::var("SEED").unwrap().parse().unwrap();
    let pol = Policy::open(&dir).unwrap();
    let set = PolicySet::from(Nets::from_policy(&pol).unwrap());
    let mut base = Scenario::default();
    base.rta.set = "off".into();
    base.agents.controller = ControllerKind::Nncs;
    let sc = Task::InspectionMulti.scenario(&base, seed, None, None);
    let mut m = Mission::with_nets(&sc, Some(&set)).unwrap();
    let mut last: std::collections::BTreeMap<String, (Option<u16>, f64)> = Default::default();
    while !m.done() {
        m.step().unwrap();
        let t = m.world().t_s;
        let xs: Vec<_> = m
            .world()
            .deputies()
            .map(|d| (d.id, d.x_hill, d.delta_v_mps))
            .collect();
        for (id, fs) in m.crew.iter_mut() {
            let Some(g) = fs.controller.guidance_mut() else {
                continue;
            };
            let Some((_, x, dv)) = xs.iter().find(|(i, _, _)| i == id) else {
                continue;
            };
            let r = x.fixed_rows::<3>(0).norm();
            let v = x.fixed_rows::<3>(3).norm();
            if let Some(tg) = &g.target {
                let key = (tg.viewpoint, tg.arrival_t_s);
                if last.get(&format!("{id:?}")) != Some(&key) {
                    println!("t {t:6.0} dep {id} NEW hop vp {:?} arrive {:.0} (hop {:.0} s) r {r:.1} v {v:.3} |wp| {:.1} dv {dv:.2}", tg.viewpoint, tg.arrival_t_s, tg.arrival_t_s - t, tg.r_hill_m.norm());
                    last.insert(format!("{id:?}"), key);
                }
            }
            if (r < 25.0 && (t as u64) % 10 == 0)
                || ((t as u64) % 200 == 0 && std::env::var("ALL").is_ok())
            {
                println!(
                    "t {t:6.0} dep {id} r {r:.1} v {v:.3} dv {dv:.2} x {:?}",
                    x.as_slice()
                );
            }
        }
    }
}
