//! Deep Q-learning (Mnih et al. 2015) with an action-in Q-network:
//! Q(s, a) = MLP(φ(s, a)) → 1, where each state offers a set of candidate
//! actions described by feature rows. Double DQN targets (van Hasselt et
//! al. 2016): the online network picks argmax over the next candidates,
//! the target network values it; Huber loss; uniform replay; the target
//! network is copied every `target_every` gradient steps.
//!
//! The high-level planner learns with it (candidates = feasible hops); a
//! plain discrete environment is wrapped with φ(s, a) = [obs, one-hot(a)]
//! by [`train_on_env`] (the smoke test).

use crate::mlp::{init, Adam, Backprop, Mlp, Workspace};
use crate::ppo::DiscreteEnv;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DqnConfig {
    pub hidden: Vec<usize>,
    pub lr: f64,
    pub gamma: f64,
    pub batch: usize,
    pub buffer: usize,
    pub target_every: u64,
    pub huber_delta: f64,
    pub max_grad_norm: f64,
    pub seed: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            lr: 5e-4,
            gamma: 0.95,
            batch: 64,
            buffer: 50_000,
            target_every: 250,
            huber_delta: 1.0,
            max_grad_norm: 10.0,
            seed: 0,
        }
    }
}

/// One transition: the chosen candidate's features, the reward, and the
/// next state's candidates (empty when `done`).
#[derive(Debug, Clone)]
pub struct Transition {
    pub feat: Vec<f32>,
    pub reward: f64,
    pub done: bool,
    pub next: Vec<f32>,
}

#[derive(Debug, Clone)]
pub struct Dqn {
    pub q: Mlp,
    pub target: Mlp,
    pub opt: Adam,
    pub cfg: DqnConfig,
    feat_len: usize,
    buffer: VecDeque<Transition>,
    rng: ChaCha8Rng,
    pub grad_steps: u64,
    ws: Workspace,
    x: Vec<f64>,
    grad: Vec<f64>,
}

impl Dqn {
    pub fn new(feat_len: usize, cfg: DqnConfig) -> Self {
        let mut sizes = vec![feat_len];
        sizes.extend(&cfg.hidden);
        sizes.push(1);
        let q = init(&sizes, cfg.seed, 0.1);
        let mut opt = Adam::new(q.params.len(), cfg.lr);
        opt.max_grad_norm = Some(cfg.max_grad_norm);
        Self {
            target: q.clone(),
            grad: vec![0.0; q.params.len()],
            q,
            opt,
            feat_len,
            buffer: VecDeque::with_capacity(cfg.buffer),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xd9),
            grad_steps: 0,
            ws: Workspace::default(),
            x: vec![0.0; feat_len],
            cfg,
        }
    }

    pub fn feat_len(&self) -> usize {
        self.feat_len
    }

    pub fn buffer_len(&self) -> usize {
        self.buffer.len()
    }

    pub fn push(&mut self, t: Transition) {
        if t.feat.len() != self.feat_len || !t.next.len().is_multiple_of(self.feat_len) {
            return;
        }
        if self.buffer.len() == self.cfg.buffer {
            self.buffer.pop_front();
        }
        self.buffer.push_back(t);
    }

    fn value(net: &Mlp, row: &[f32], x: &mut [f64], ws: &mut Workspace) -> f64 {
        for (xi, r) in x.iter_mut().zip(row) {
            *xi = *r as f64;
        }
        net.forward(x, ws)[0]
    }

    /// Q of each candidate row; the index of the best.
    pub fn best(&mut self, rows: &[f32]) -> Option<(usize, f64)> {
        let f = self.feat_len;
        let mut best: Option<(usize, f64)> = None;
        for (k, row) in rows.chunks_exact(f).enumerate() {
            let q = Self::value(&self.q, row, &mut self.x, &mut self.ws);
            if best.is_none_or(|(_, b)| q > b) {
                best = Some((k, q));
            }
        }
        best
    }

    /// One gradient step on a uniformly sampled minibatch; returns the mean
    /// loss (None until the buffer holds a batch).
    pub fn train_step(&mut self) -> Option<f64> {
        let n = self.buffer.len();
        if n < self.cfg.batch {
            return None;
        }
        let f = self.feat_len;
        self.grad.iter_mut().for_each(|g| *g = 0.0);
        let w = 1.0 / self.cfg.batch as f64;
        let mut loss = 0.0;
        for _ in 0..self.cfg.batch {
            let i = self.rng.random_range(0..n);
            let t = &self.buffer[i];
            // Double DQN: online argmax, target value.
            let mut y = t.reward;
            if !t.done && !t.next.is_empty() {
                let mut best: Option<(usize, f64)> = None;
                for (k, row) in t.next.chunks_exact(f).enumerate() {
                    let q = Self::value(&self.q, row, &mut self.x, &mut self.ws);
                    if best.is_none_or(|(_, b)| q > b) {
                        best = Some((k, q));
                    }
                }
                if let Some((k, _)) = best {
                    let row = &t.next[k * f..(k + 1) * f];
                    y += self.cfg.gamma * Self::value(&self.target, row, &mut self.x, &mut self.ws);
                }
            }
            let q = Self::value(&self.q, &t.feat, &mut self.x, &mut self.ws);
            let e = q - y;
            let d = self.cfg.huber_delta;
            // Huber loss and its derivative.
            let (l, dl) = if e.abs() <= d {
                (0.5 * e * e, e)
            } else {
                (d * (e.abs() - 0.5 * d), d * e.signum())
            };
            loss += l * w;
            self.q.backward(&[dl * w], &mut self.ws, &mut self.grad);
        }
        self.opt.step(&mut self.q.params, &self.grad);
        self.grad_steps += 1;
        if self.grad_steps.is_multiple_of(self.cfg.target_every) {
            self.target.params.copy_from_slice(&self.q.params);
        }
        Some(loss)
    }
}

/// φ(s, a) = [obs, one-hot(a)] rows for every action of a discrete env.
fn onehot_rows(obs: &[f64], n_actions: usize, out: &mut Vec<f32>) {
    out.clear();
    for a in 0..n_actions {
        out.extend(obs.iter().map(|&x| x as f32));
        out.extend((0..n_actions).map(|k| if k == a { 1.0 } else { 0.0 }));
    }
}

/// Train on a plain discrete environment for `steps` steps, ε decaying
/// linearly from 1 to `eps_end` over the first half; one gradient step
/// per environment step. Returns the trained learner.
pub fn train_on_env<E: DiscreteEnv>(env: &mut E, steps: u64, eps_end: f64, cfg: DqnConfig) -> Dqn {
    let (ol, na) = (env.obs_len(), env.n_actions());
    let f = ol + na;
    let mut dqn = Dqn::new(f, cfg.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(7));
    let mut obs = vec![0.0; ol];
    let mut seed = cfg.seed.wrapping_mul(1_000_003);
    env.reset(seed, &mut obs);
    let mut rows = Vec::new();
    let mut next_rows = Vec::new();
    onehot_rows(&obs, na, &mut rows);
    for s in 0..steps {
        let frac = (s as f64 / (steps as f64 / 2.0)).min(1.0);
        let eps = 1.0 + (eps_end - 1.0) * frac;
        let a = if rng.random::<f64>() < eps {
            rng.random_range(0..na)
        } else {
            dqn.best(&rows).map(|(k, _)| k).unwrap_or(0)
        };
        let (r, term, trunc) = env.step(a, &mut obs);
        onehot_rows(&obs, na, &mut next_rows);
        dqn.push(Transition {
            feat: rows[a * f..(a + 1) * f].to_vec(),
            reward: r,
            done: term,
            next: if term { Vec::new() } else { next_rows.clone() },
        });
        dqn.train_step();
        if term || trunc {
            seed = seed.wrapping_add(1);
            env.reset(seed, &mut obs);
            onehot_rows(&obs, na, &mut rows);
        } else {
            std::mem::swap(&mut rows, &mut next_rows);
        }
    }
    dqn
}

/// Greedy action of a learner trained by [`train_on_env`].
pub fn greedy_on_env(dqn: &mut Dqn, obs: &[f64], n_actions: usize) -> usize {
    let mut rows = Vec::new();
    onehot_rows(obs, n_actions, &mut rows);
    dqn.best(&rows).map(|(k, _)| k).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reach x = 5 on a line of 0..=7 from a random start (actions: left,
    /// stay, right); −0.1 per step, +1 on arrival, 20-step horizon.
    struct Line {
        x: i32,
        t: u32,
    }

    impl DiscreteEnv for Line {
        fn obs_len(&self) -> usize {
            1
        }
        fn n_actions(&self) -> usize {
            3
        }
        fn reset(&mut self, seed: u64, obs: &mut [f64]) {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            self.x = r.random_range(0..5);
            self.t = 0;
            obs[0] = self.x as f64 / 7.0;
        }
        fn step(&mut self, a: usize, obs: &mut [f64]) -> (f64, bool, bool) {
            self.x = (self.x + a as i32 - 1).clamp(0, 7);
            self.t += 1;
            obs[0] = self.x as f64 / 7.0;
            if self.x == 5 {
                (1.0, true, false)
            } else {
                (-0.1, false, self.t >= 20)
            }
        }
    }

    fn evaluate(mut policy: impl FnMut(&[f64]) -> usize) -> (f64, u32) {
        let mut env = Line { x: 0, t: 0 };
        let mut obs = [0.0];
        let (mut total, mut reached) = (0.0, 0);
        for seed in 500..540 {
            env.reset(seed, &mut obs);
            loop {
                let (r, term, trunc) = env.step(policy(&obs), &mut obs);
                total += r;
                reached += term as u32;
                if term || trunc {
                    break;
                }
            }
        }
        (total / 40.0, reached)
    }

    #[test]
    fn dqn_learns_to_walk_to_the_goal() {
        let cfg = DqnConfig {
            hidden: vec![32, 32],
            lr: 2e-3,
            gamma: 0.9,
            batch: 32,
            target_every: 100,
            seed: 3,
            ..DqnConfig::default()
        };
        let mut env = Line { x: 0, t: 0 };
        let mut dqn = train_on_env(&mut env, 6_000, 0.05, cfg);
        let (stay, stay_reached) = evaluate(|_| 1);
        let (learned, reached) = evaluate(|o| greedy_on_env(&mut dqn, o, 3));
        eprintln!("stay {stay:.3} ({stay_reached}/40), learned {learned:.3} ({reached}/40)");
        // Staying never arrives (start < 5); the learned policy always does,
        // in the fewest steps: return = 1 − 0.1·(5 − x0 − 1) ≥ 0.6.
        assert_eq!(stay_reached, 0);
        assert_eq!(reached, 40, "learned return {learned}");
        assert!(learned > 0.6, "{learned}");
    }
}
