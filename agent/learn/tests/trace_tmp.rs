use halo_flight::policy::docking::docking_spec;
use halo_flight::policy::nncs::NNCS_HEADS;
use halo_flight::policy::Policy;
use halo_learn::docking::{speed_limit_mps, DockingConfig, DockingEnv, DOCKING_OBS_LEN};
use halo_learn::mlp::Workspace;
use halo_learn::ppo::{greedy_action, DiscreteEnv};

#[test]
fn trace() {
    let seed: u64 = std::env::var("SEED").unwrap().parse().unwrap();
    let p = Policy::load(&halo_flight::policy::resolve("docking").unwrap()).unwrap();
    let net = p.network("docking", &docking_spec()).unwrap();
    let cfg = DockingConfig {
        rta: None,
        ..DockingConfig::default()
    };
    let mut env = DockingEnv::new(cfg).unwrap();
    let mut obs = [0.0; DOCKING_OBS_LEN];
    env.reset(seed, &mut obs);
    let mut ws = Workspace::default();
    loop {
        let a = greedy_action(net.forward(&obs, &mut ws), &NNCS_HEADS);
        let x0 = *env.state();
        let v_before = env.violations;
        let (_, term, trunc) = env.step(a, &mut obs);
        let x = env.state();
        let r = x.fixed_rows::<3>(0).norm();
        let s = x.fixed_rows::<3>(3).norm();
        let lim = speed_limit_mps(r.max(0.5));
        let flag = if env.violations > v_before {
            "VIOL"
        } else {
            ""
        };
        println!(
            "t {:5} r {:8.3} v {:.4} lim {:.4} gap {:+.4} a {:2} x0v {:.4} {}",
            env.t_s(),
            r,
            s,
            lim,
            lim - s,
            a,
            x0.fixed_rows::<3>(3).norm(),
            flag
        );
        if term || trunc {
            break;
        }
    }
}
