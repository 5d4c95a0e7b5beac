//! PPO against small control problems it must solve.

use super::*;

/// 1-D double integrator: push (−1, 0, +1) to bring x to 0 and keep it
/// there; reward −(x² + 0.1v²)·dt per step, 100 steps of 0.1 s.
struct DoubleIntegrator {
    x: f64,
    v: f64,
    t: u32,
}

impl DiscreteEnv for DoubleIntegrator {
    fn obs_len(&self) -> usize {
        2
    }
    fn n_actions(&self) -> usize {
        3
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        self.x = r.random_range(-1.0..1.0);
        self.v = 0.0;
        self.t = 0;
        obs.copy_from_slice(&[self.x, self.v]);
    }
    fn step(&mut self, a: usize, obs: &mut [f64]) -> (f64, bool, bool) {
        let dt = 0.1;
        let acc = a as f64 - 1.0;
        self.v += acc * dt;
        self.x += self.v * dt;
        self.t += 1;
        obs.copy_from_slice(&[self.x, self.v]);
        let r = -(self.x * self.x + 0.1 * self.v * self.v) * dt;
        (r, false, self.t >= 100)
    }
}

fn evaluate(mut policy: impl FnMut(&[f64]) -> usize) -> f64 {
    let mut env = DoubleIntegrator {
        x: 0.0,
        v: 0.0,
        t: 0,
    };
    let mut obs = [0.0; 2];
    let mut total = 0.0;
    for seed in 1000..1050 {
        DiscreteEnv::reset(&mut env, seed, &mut obs);
        loop {
            let (r, _, trunc) = DiscreteEnv::step(&mut env, policy(&obs), &mut obs);
            total += r;
            if trunc {
                break;
            }
        }
    }
    total / 50.0
}

impl ContinuousEnv for DoubleIntegrator {
    fn obs_len(&self) -> usize {
        2
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        DiscreteEnv::reset(self, seed, obs)
    }
    fn step(&mut self, a: &[f64], obs: &mut [f64]) -> (f64, bool, bool) {
        let dt = 0.1;
        self.v += a[0].clamp(-1.0, 1.0) * dt;
        self.x += self.v * dt;
        self.t += 1;
        obs.copy_from_slice(&[self.x, self.v]);
        let r = -(self.x * self.x + 0.1 * self.v * self.v) * dt;
        (r, false, self.t >= 100)
    }
}

#[test]
fn gaussian_ppo_learns_to_stabilise_a_double_integrator() {
    let cfg = PpoConfig {
        hidden: vec![32, 32],
        n_steps: 512,
        lr: 3e-3,
        ent_coef: 0.0,
        seed: 4,
        ..PpoConfig::default()
    };
    let mut ppo = GaussianPpo::new(2, 1, cfg);
    let mut env = DoubleIntegrator {
        x: 0.0,
        v: 0.0,
        t: 0,
    };
    ppo.train(&mut env, 60_000, |_| {});
    let coast = evaluate(|_| 1);
    // Continuous actions through the discrete evaluator: run it directly.
    let mut ws = Workspace::default();
    let mut total = 0.0;
    let mut obs = [0.0; 2];
    for seed in 1000..1050 {
        DiscreteEnv::reset(&mut env, seed, &mut obs);
        loop {
            let a = [ppo.mean(&obs, &mut ws)[0]];
            let (r, _, trunc) = ContinuousEnv::step(&mut env, &a, &mut obs);
            total += r;
            if trunc {
                break;
            }
        }
    }
    let learned = total / 50.0;
    eprintln!(
        "coast {coast:.3}, gaussian learned {learned:.3}, log σ {:?}",
        ppo.log_std
    );
    assert!(learned > 0.5 * coast, "learned {learned} vs coast {coast}");
}

#[test]
fn ppo_learns_to_stabilise_a_double_integrator() {
    // Per-sample and batched (matrix-product) gradients both learn it.
    let mut nets = Vec::new();
    for batched in [false, true] {
        let cfg = PpoConfig {
            hidden: vec![32, 32],
            n_steps: 512,
            lr: 3e-3,
            seed: 4,
            batched,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(2, &[3], cfg);
        let mut env = DoubleIntegrator {
            x: 0.0,
            v: 0.0,
            t: 0,
        };
        let mut last = None;
        ppo.train(&mut env, 60_000, |_, p| {
            if p.mean_return.is_some() {
                last = p.mean_return;
            }
        });
        let coast = evaluate(|_| 1);
        let mut ws = Workspace::default();
        let learned = evaluate(|o| ppo.greedy(o, &mut ws));
        eprintln!("batched {batched}: coast {coast:.3}, learned {learned:.3}, last training return {last:?}");
        // Coasting keeps the initial offset: ≈ −E[x²]·10 s = −3.3.
        assert!(coast < -2.5, "{coast}");
        assert!(
            learned > 0.5 * coast,
            "batched {batched}: learned {learned} vs coast {coast} (training return {last:?})"
        );
        nets.push(ppo.policy);
    }
    // The batched sums run in another order, so from one seed the two
    // train different (each deterministic) networks.
    let gap = nets[0]
        .params
        .iter()
        .zip(&nets[1].params)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(gap > 0.0, "the batched sums run in another order");
}
