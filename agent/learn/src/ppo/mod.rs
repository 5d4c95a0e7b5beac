//! Proximal policy optimisation (Schulman et al. 2017) for discrete and
//! multi-discrete actions: clipped surrogate objective, generalised
//! advantage estimation (Schulman et al. 2016), entropy bonus, separate
//! policy and value MLPs trained with Adam.
//!
//! A multi-discrete action space (e.g. 3 thrust levels on each of 3 axes,
//! Hamilton et al. 2024) has one softmax head per component; the joint
//! log-probability is the sum over heads, and so is the entropy.

use crate::mlp::{init, Adam, Backprop, BatchWorkspace, Batched, Mlp, Workspace};
pub use halo_flight::policy::actions::{greedy_action, join_action, split_action};
use nalgebra::DMatrix;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An episodic environment with a fixed-length observation and a discrete
/// action set.
pub trait DiscreteEnv {
    fn obs_len(&self) -> usize;
    fn n_actions(&self) -> usize;
    /// Sizes of independent categorical heads whose mixed-radix product is
    /// the action index (first head most significant). One head of
    /// `n_actions` by default; `[3, 3, 3]` for per-axis thrust levels.
    fn heads(&self) -> Vec<usize> {
        vec![self.n_actions()]
    }
    /// Start an episode; the observation goes into `obs`.
    fn reset(&mut self, seed: u64, obs: &mut [f64]);
    /// Apply `action`; returns (reward, terminated, truncated), the next
    /// observation into `obs`.
    fn step(&mut self, action: usize, obs: &mut [f64]) -> (f64, bool, bool);
}

impl<E: DiscreteEnv + ?Sized> DiscreteEnv for Box<E> {
    fn obs_len(&self) -> usize {
        (**self).obs_len()
    }
    fn n_actions(&self) -> usize {
        (**self).n_actions()
    }
    fn heads(&self) -> Vec<usize> {
        (**self).heads()
    }
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        (**self).reset(seed, obs)
    }
    fn step(&mut self, action: usize, obs: &mut [f64]) -> (f64, bool, bool) {
        (**self).step(action, obs)
    }
}

#[derive(Debug, Clone)]
pub struct PpoConfig {
    pub hidden: Vec<usize>,
    pub n_steps: usize,
    pub epochs: usize,
    pub minibatch: usize,
    pub gamma: f64,
    pub gae_lambda: f64,
    pub clip: f64,
    pub lr: f64,
    pub ent_coef: f64,
    pub vf_coef: f64,
    pub max_grad_norm: f64,
    pub seed: u64,
    /// Over what the advantages are standardised before each gradient step.
    pub adv_norm: AdvNorm,
    /// Linear learning-rate decay to 0 over this many environment steps
    /// (None: constant).
    pub lr_decay_steps: Option<u64>,
    /// Minibatch gradients as matrix products ([`crate::mlp::Batched`]):
    /// several times faster on wide layers, the same gradient to rounding,
    /// but not bit-identical to the per-sample passes.
    pub batched: bool,
}

/// Where PPO's advantage standardisation takes its mean and spread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AdvNorm {
    /// Each minibatch's own (Stable-Baselines3, CleanRL).
    #[default]
    Minibatch,
    /// The whole rollout's, once per update (RLlib's `standardize_fields`).
    Batch,
}

impl PpoConfig {
    /// The learning rate for the update that starts after `steps`
    /// environment steps: `lr`, or decayed linearly to 0 at
    /// `lr_decay_steps` (Schulman et al. 2017's Atari schedule).
    pub fn lr_at(&self, steps: u64) -> f64 {
        match self.lr_decay_steps {
            Some(total) if total > 0 => self.lr * (1.0 - (steps as f64 / total as f64).min(1.0)),
            _ => self.lr,
        }
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            n_steps: 256,
            epochs: 4,
            minibatch: 64,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            lr: 3e-4,
            ent_coef: 0.01,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            seed: 0,
            adv_norm: AdvNorm::Minibatch,
            lr_decay_steps: None,
            batched: false,
        }
    }
}

/// Progress after each update.
#[derive(Debug, Clone, Copy, Default)]
pub struct PpoProgress {
    pub steps: u64,
    /// Mean undiscounted return of the episodes that ended in this rollout.
    pub mean_return: Option<f64>,
    pub episodes: u64,
}

/// Softmax of `logits` into `p` (numerically stable).
fn softmax(logits: &[f64], p: &mut Vec<f64>) {
    let m = logits.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    p.clear();
    p.extend(logits.iter().map(|z| (z - m).exp()));
    let s: f64 = p.iter().sum();
    p.iter_mut().for_each(|x| *x /= s);
}

/// GAE(λ) advantages and returns of a rollout (Schulman et al. 2016):
/// δₜ = rₜ + γ V(sₜ₊₁) − V(sₜ), Aₜ = δₜ + γλ Aₜ₊₁, cut at episode ends.
fn gae(
    rew: &[f64],
    val: &[f64],
    done: &[bool],
    last_v: f64,
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = rew.len();
    let mut adv = vec![0.0; n];
    let mut next_v = last_v;
    let mut acc = 0.0;
    for t in (0..n).rev() {
        let nonterminal = if done[t] { 0.0 } else { 1.0 };
        let delta = rew[t] + gamma * next_v * nonterminal - val[t];
        acc = delta + gamma * lambda * nonterminal * acc;
        adv[t] = acc;
        next_v = val[t];
    }
    let ret = adv.iter().zip(val).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// Episode bookkeeping of a PPO rollout, shared by the discrete and the
/// Gaussian learner.
struct Episodes {
    seed: u64,
    ret: f64,
    finished: u64,
    ret_sum: f64,
}

impl Episodes {
    fn new(seed: u64) -> Self {
        Self {
            seed,
            ret: 0.0,
            finished: 0,
            ret_sum: 0.0,
        }
    }

    /// Whether step outcome (r, terminated, truncated) needs V(s′): a
    /// truncated episode is bootstrapped from its last state.
    fn bootstraps((_, term, trunc): (f64, bool, bool)) -> bool {
        trunc && !term
    }

    /// Record a step's outcome, with `v_next` = V(s′) when
    /// [`Self::bootstraps`]; returns (the stored reward, done). At an
    /// episode end the caller resets the environment with `self.seed`.
    fn record(
        &mut self,
        (r, term, trunc): (f64, bool, bool),
        gamma: f64,
        v_next: Option<f64>,
    ) -> (f64, bool) {
        self.ret += r;
        let stored = match v_next {
            Some(v) => r + gamma * v,
            None => r,
        };
        let done = term || trunc;
        if done {
            self.finished += 1;
            self.ret_sum += self.ret;
            self.ret = 0.0;
            self.seed = self.seed.wrapping_add(1);
        }
        (stored, done)
    }

    /// Mean return of the episodes finished since the last call.
    fn take_mean_return(&mut self) -> (Option<f64>, u64) {
        let n = self.finished;
        let mean = (n > 0).then(|| self.ret_sum / n as f64);
        (self.finished, self.ret_sum) = (0, 0.0);
        (mean, n)
    }
}

/// Mean and standard deviation (floored at 1e-8) of a minibatch's
/// advantages, for their normalisation.
fn minibatch_stats(mb: &[usize], adv: &[f64]) -> (f64, f64) {
    let mean = mb.iter().map(|&i| adv[i]).sum::<f64>() / mb.len() as f64;
    let var = mb.iter().map(|&i| (adv[i] - mean).powi(2)).sum::<f64>() / mb.len() as f64;
    (mean, var.sqrt().max(1e-8))
}

/// ∂(−clipped surrogate)/∂log π for probability ratio `ratio` and
/// normalised advantage `a_hat` (Schulman et al. 2017): the gradient
/// flows only where the unclipped term is the minimum.
fn surrogate_grad(ratio: f64, a_hat: f64, clip: f64) -> f64 {
    let clipped = (a_hat > 0.0 && ratio > 1.0 + clip) || (a_hat < 0.0 && ratio < 1.0 - clip);
    if clipped {
        0.0
    } else {
        -ratio * a_hat
    }
}

/// An episodic environment with continuous actions in [−1, 1]ᵈ.
pub trait ContinuousEnv {
    fn obs_len(&self) -> usize;
    fn act_dim(&self) -> usize;
    fn reset(&mut self, seed: u64, obs: &mut [f64]);
    /// Apply `action` (each component clamped to [−1, 1] by the env).
    fn step(&mut self, action: &[f64], obs: &mut [f64]) -> (f64, bool, bool);
}

/// PPO with a diagonal Gaussian policy: the MLP gives the mean, a learned
/// state-independent log σ per dimension; the same clipped surrogate,
/// GAE and value loss as [`Ppo`]. Evaluation uses the mean.
#[derive(Debug, Clone)]
pub struct GaussianPpo {
    pub policy: Mlp,
    pub log_std: Vec<f64>,
    pub value: Mlp,
    pub cfg: PpoConfig,
    pub steps_done: u64,
}

/// log N(a; μ, σ²) summed over dimensions.
fn gauss_logp(a: &[f64], mu: &[f64], log_std: &[f64]) -> f64 {
    let half_log_2pi = 0.5 * (std::f64::consts::TAU).ln();
    a.iter()
        .zip(mu)
        .zip(log_std)
        .map(|((a, m), ls)| {
            let z = (a - m) / ls.exp();
            -0.5 * z * z - ls - half_log_2pi
        })
        .sum()
}

impl GaussianPpo {
    pub fn new(obs_len: usize, act_dim: usize, cfg: PpoConfig) -> Self {
        let mut ps = vec![obs_len];
        ps.extend(&cfg.hidden);
        let mut vs = ps.clone();
        ps.push(act_dim);
        vs.push(1);
        Self {
            policy: init(&ps, cfg.seed, 0.01),
            log_std: vec![-0.5; act_dim],
            value: init(&vs, cfg.seed ^ 0x5eed, 1.0),
            cfg,
            steps_done: 0,
        }
    }

    /// The mean action, clamped to [−1, 1].
    pub fn mean<'w>(&self, obs: &[f64], ws: &'w mut Workspace) -> &'w [f64] {
        self.policy.forward(obs, ws)
    }

    pub fn train<E: ContinuousEnv>(
        &mut self,
        env: &mut E,
        total_steps: u64,
        mut progress: impl FnMut(PpoProgress),
    ) {
        let cfg = self.cfg.clone();
        let (ol, ad) = (env.obs_len(), env.act_dim());
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(11));
        let normal = |rng: &mut ChaCha8Rng| -> f64 {
            // Box–Muller.
            let u1: f64 = rng.random::<f64>().max(1e-300);
            let u2: f64 = rng.random();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let mut pi_opt = Adam::new(self.policy.params.len(), cfg.lr);
        let mut s_opt = Adam::new(ad, cfg.lr);
        let mut v_opt = Adam::new(self.value.params.len(), cfg.lr);
        pi_opt.max_grad_norm = Some(cfg.max_grad_norm);
        v_opt.max_grad_norm = Some(cfg.max_grad_norm);
        let mut ws = Workspace::default();
        let n = cfg.n_steps;
        let mut obs_buf = vec![0.0; n * ol];
        let mut act_buf = vec![0.0; n * ad];
        let (mut logp, mut rew, mut val, mut done) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![false; n]);
        let mut obs = vec![0.0; ol];
        let mut a = vec![0.0; ad];
        let mut eps = Episodes::new(cfg.seed.wrapping_mul(1_000_003));
        env.reset(eps.seed, &mut obs);
        let mut idx: Vec<usize> = (0..n).collect();
        let mut pi_grad = vec![0.0; self.policy.params.len()];
        let mut s_grad = vec![0.0; ad];
        let mut v_grad = vec![0.0; self.value.params.len()];
        let mut d_mu = vec![0.0; ad];
        while self.steps_done < total_steps {
            for t in 0..n {
                obs_buf[t * ol..(t + 1) * ol].copy_from_slice(&obs);
                let mu = self.policy.forward(&obs, &mut ws).to_vec();
                for k in 0..ad {
                    a[k] = mu[k] + self.log_std[k].exp() * normal(&mut rng);
                }
                act_buf[t * ad..(t + 1) * ad].copy_from_slice(&a);
                logp[t] = gauss_logp(&a, &mu, &self.log_std);
                val[t] = self.value.forward(&obs, &mut ws)[0];
                let step = env.step(&a, &mut obs);
                let v_next =
                    Episodes::bootstraps(step).then(|| self.value.forward(&obs, &mut ws)[0]);
                (rew[t], done[t]) = eps.record(step, cfg.gamma, v_next);
                if done[t] {
                    env.reset(eps.seed, &mut obs);
                }
            }
            self.steps_done += n as u64;
            let last_v = self.value.forward(&obs, &mut ws)[0];
            let (adv, ret) = gae(&rew, &val, &done, last_v, cfg.gamma, cfg.gae_lambda);
            for _ in 0..cfg.epochs {
                idx.shuffle(&mut rng);
                for mb in idx.chunks(cfg.minibatch.max(1)) {
                    let (mean, sd) = minibatch_stats(mb, &adv);
                    pi_grad.iter_mut().for_each(|g| *g = 0.0);
                    s_grad.iter_mut().for_each(|g| *g = 0.0);
                    v_grad.iter_mut().for_each(|g| *g = 0.0);
                    let w = 1.0 / mb.len() as f64;
                    for &i in mb {
                        let o = &obs_buf[i * ol..(i + 1) * ol];
                        let ai = &act_buf[i * ad..(i + 1) * ad];
                        let a_hat = (adv[i] - mean) / sd;
                        let mu = self.policy.forward(o, &mut ws).to_vec();
                        let lp = gauss_logp(ai, &mu, &self.log_std);
                        let ratio = (lp - logp[i]).exp();
                        let d_lp = surrogate_grad(ratio, a_hat, cfg.clip);
                        // ∂log p/∂μ = (a − μ)/σ²; ∂log p/∂log σ = z² − 1;
                        // entropy Σ (log σ + ½ log 2πe): ∂H/∂log σ = 1.
                        for k in 0..ad {
                            let s2 = (2.0 * self.log_std[k]).exp();
                            let diff = ai[k] - mu[k];
                            d_mu[k] = w * d_lp * diff / s2;
                            s_grad[k] += w * (d_lp * (diff * diff / s2 - 1.0) - cfg.ent_coef);
                        }
                        self.policy.backward(&d_mu, &mut ws, &mut pi_grad);
                        let v = self.value.forward(o, &mut ws)[0];
                        self.value.backward(
                            &[w * cfg.vf_coef * (v - ret[i])],
                            &mut ws,
                            &mut v_grad,
                        );
                    }
                    pi_opt.step(&mut self.policy.params, &pi_grad);
                    s_opt.step(&mut self.log_std, &s_grad);
                    self.log_std
                        .iter_mut()
                        .for_each(|l| *l = l.clamp(-5.0, 1.0));
                    v_opt.step(&mut self.value.params, &v_grad);
                }
            }
            let (mean_return, episodes) = eps.take_mean_return();
            progress(PpoProgress {
                steps: self.steps_done,
                mean_return,
                episodes,
            });
        }
    }
}

/// ∂L/∂logits of one sample, × `w` (its share of the minibatch), into
/// `d`: the clipped surrogate's gradient through each head's softmax,
/// less the entropy bonus's. `old` is the action taken and its log π at
/// the rollout; `a_hat` its normalised advantage.
#[allow(clippy::too_many_arguments)]
fn logit_grad(
    logits: &[f64],
    heads: &[usize],
    (action, logp_old): (usize, f64),
    a_hat: f64,
    w: f64,
    cfg: &PpoConfig,
    (p, parts): (&mut Vec<f64>, &mut Vec<usize>),
    d: &mut [f64],
) {
    softmax_heads(logits, heads, p);
    split_action(action, heads, parts);
    let mut lp = 0.0;
    let mut off = 0;
    for (k, &h) in heads.iter().enumerate() {
        lp += p[off + parts[k]].max(1e-300).ln();
        off += h;
    }
    let ratio = (lp - logp_old).exp();
    let d_lp = surrogate_grad(ratio, a_hat, cfg.clip);
    // Per head: H = −Σ p log p; ∂H/∂zₖ = −pₖ(log pₖ + H);
    // ∂log pₐ/∂zₖ = 1[k = a] − pₖ.
    let mut off = 0;
    for (k, &hn) in heads.iter().enumerate() {
        let seg = &p[off..off + hn];
        let h: f64 = -seg.iter().map(|&q| q * q.max(1e-300).ln()).sum::<f64>();
        for (j, &pj) in seg.iter().enumerate() {
            let onehot = if j == parts[k] { 1.0 } else { 0.0 };
            let dh = -pj * (pj.max(1e-300).ln() + h);
            d[off + j] = w * (d_lp * (onehot - pj) - cfg.ent_coef * dh);
        }
        off += hn;
    }
}

/// Per-head softmax of `logits` into `p` (same layout as the logits).
fn softmax_heads(logits: &[f64], heads: &[usize], p: &mut Vec<f64>) {
    p.clear();
    let mut o = 0;
    let mut seg = Vec::new();
    for &h in heads {
        softmax(&logits[o..o + h], &mut seg);
        p.extend_from_slice(&seg);
        o += h;
    }
}

/// The trained pair.
#[derive(Debug, Clone)]
pub struct Ppo {
    pub policy: Mlp,
    pub value: Mlp,
    pub cfg: PpoConfig,
    pub heads: Vec<usize>,
    /// Optimiser state and environment steps so far: a checkpoint of these
    /// resumes training where it stopped.
    pub pi_opt: Adam,
    pub v_opt: Adam,
    pub steps_done: u64,
    pub episodes_done: u64,
}

impl Ppo {
    /// A fresh pair for `heads` (see [`DiscreteEnv::heads`]).
    pub fn new(obs_len: usize, heads: &[usize], cfg: PpoConfig) -> Self {
        let mut ps = vec![obs_len];
        ps.extend(&cfg.hidden);
        let mut vs = ps.clone();
        ps.push(heads.iter().sum());
        vs.push(1);
        let policy = init(&ps, cfg.seed, 0.01);
        let value = init(&vs, cfg.seed ^ 0x5eed, 1.0);
        let mut pi_opt = Adam::new(policy.params.len(), cfg.lr);
        let mut v_opt = Adam::new(value.params.len(), cfg.lr);
        pi_opt.max_grad_norm = Some(cfg.max_grad_norm);
        v_opt.max_grad_norm = Some(cfg.max_grad_norm);
        Self {
            policy,
            value,
            cfg,
            heads: heads.to_vec(),
            pi_opt,
            v_opt,
            steps_done: 0,
            episodes_done: 0,
        }
    }

    /// The most likely action (deterministic evaluation).
    pub fn greedy(&self, obs: &[f64], ws: &mut Workspace) -> usize {
        greedy_action(self.policy.forward(obs, ws), &self.heads)
    }

    /// Train on `env` until `total_steps` environment steps have been taken
    /// in all (counting earlier calls, so a restored checkpoint resumes),
    /// calling `progress` after each update.
    pub fn train<E: DiscreteEnv>(
        &mut self,
        env: &mut E,
        total_steps: u64,
        mut progress: impl FnMut(&Ppo, PpoProgress),
    ) {
        let cfg = self.cfg.clone();
        let ol = env.obs_len();
        let heads = self.heads.clone();
        assert_eq!(
            heads,
            env.heads(),
            "policy heads do not match the environment"
        );
        let nh = heads.len();
        let na: usize = heads.iter().sum();
        let mut parts = vec![0usize; nh];
        // Streams depend on where training (re)starts, so a resumed run is
        // deterministic too.
        let mut rng =
            ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(1) ^ self.steps_done.rotate_left(17));
        let mut ws = Workspace::default();
        let mut p = Vec::with_capacity(na);
        let n = cfg.n_steps;
        let mut obs_buf = vec![0.0; n * ol];
        let (mut act, mut logp, mut rew, mut val, mut done) = (
            vec![0usize; n],
            vec![0.0; n],
            vec![0.0; n],
            vec![0.0; n],
            vec![false; n],
        );
        let mut obs = vec![0.0; ol];
        let mut eps = Episodes::new(
            cfg.seed
                .wrapping_mul(1_000_003)
                .wrapping_add(self.episodes_done),
        );
        env.reset(eps.seed, &mut obs);
        let mut steps = self.steps_done;
        let mut pi_grad = vec![0.0; self.policy.params.len()];
        let mut v_grad = vec![0.0; self.value.params.len()];
        let mut idx: Vec<usize> = (0..n).collect();
        let mut bws = BatchWorkspace::default();
        while steps < total_steps {
            for t in 0..n {
                obs_buf[t * ol..(t + 1) * ol].copy_from_slice(&obs);
                softmax_heads(self.policy.forward(&obs, &mut ws), &heads, &mut p);
                let mut o = 0;
                let mut lp = 0.0;
                for (k, &h) in heads.iter().enumerate() {
                    let u: f64 = rng.random();
                    let mut a = h - 1;
                    let mut c = 0.0;
                    for (j, pj) in p[o..o + h].iter().enumerate() {
                        c += pj;
                        if u < c {
                            a = j;
                            break;
                        }
                    }
                    parts[k] = a;
                    lp += p[o + a].max(1e-300).ln();
                    o += h;
                }
                let a = join_action(&parts, &heads);
                act[t] = a;
                logp[t] = lp;
                val[t] = self.value.forward(&obs, &mut ws)[0];
                let step = env.step(a, &mut obs);
                let v_next =
                    Episodes::bootstraps(step).then(|| self.value.forward(&obs, &mut ws)[0]);
                (rew[t], done[t]) = eps.record(step, cfg.gamma, v_next);
                if done[t] {
                    env.reset(eps.seed, &mut obs);
                }
            }
            let lr = cfg.lr_at(steps);
            (self.pi_opt.lr, self.v_opt.lr) = (lr, lr);
            steps += n as u64;
            let last_v = self.value.forward(&obs, &mut ws)[0];
            let (adv, ret) = gae(&rew, &val, &done, last_v, cfg.gamma, cfg.gae_lambda);
            // The rollout's own mean and spread, only when they are used.
            let batch = (cfg.adv_norm == AdvNorm::Batch).then(|| minibatch_stats(&idx, &adv));
            for _ in 0..cfg.epochs {
                idx.shuffle(&mut rng);
                for mb in idx.chunks(cfg.minibatch.max(1)) {
                    let (mean, sd) = batch.unwrap_or_else(|| minibatch_stats(mb, &adv));
                    pi_grad.iter_mut().for_each(|g| *g = 0.0);
                    v_grad.iter_mut().for_each(|g| *g = 0.0);
                    let w = 1.0 / mb.len() as f64;
                    let mut d_logits = vec![0.0; na];
                    let sample = |logits: &[f64],
                                  i: usize,
                                  p: &mut Vec<f64>,
                                  parts: &mut Vec<usize>,
                                  d: &mut [f64]| {
                        let a_hat = (adv[i] - mean) / sd;
                        let old = (act[i], logp[i]);
                        logit_grad(logits, &heads, old, a_hat, w, &cfg, (p, parts), d);
                    };
                    if cfg.batched {
                        let x = DMatrix::from_fn(ol, mb.len(), |r, c| obs_buf[mb[c] * ol + r]);
                        let logits = self.policy.forward_batch(&x, &mut bws).clone();
                        let mut d = DMatrix::zeros(na, mb.len());
                        for (c, &i) in mb.iter().enumerate() {
                            let col = c * na..(c + 1) * na;
                            sample(
                                &logits.as_slice()[col.clone()],
                                i,
                                &mut p,
                                &mut parts,
                                &mut d.as_mut_slice()[col],
                            );
                        }
                        self.policy.backward_batch(&d, &mut bws, &mut pi_grad);
                        let v = self.value.forward_batch(&x, &mut bws);
                        let d_v = DMatrix::from_fn(1, mb.len(), |_, c| {
                            w * cfg.vf_coef * (v[(0, c)] - ret[mb[c]])
                        });
                        self.value.backward_batch(&d_v, &mut bws, &mut v_grad);
                    } else {
                        for &i in mb {
                            let o = &obs_buf[i * ol..(i + 1) * ol];
                            let logits = self.policy.forward(o, &mut ws);
                            sample(logits, i, &mut p, &mut parts, &mut d_logits);
                            self.policy.backward(&d_logits, &mut ws, &mut pi_grad);
                            let v = self.value.forward(o, &mut ws)[0];
                            self.value.backward(
                                &[w * cfg.vf_coef * (v - ret[i])],
                                &mut ws,
                                &mut v_grad,
                            );
                        }
                    }
                    self.pi_opt.step(&mut self.policy.params, &pi_grad);
                    self.v_opt.step(&mut self.value.params, &v_grad);
                }
            }
            let (mean_return, episodes) = eps.take_mean_return();
            self.steps_done = steps;
            self.episodes_done += episodes;
            progress(
                self,
                PpoProgress {
                    steps,
                    mean_return,
                    episodes,
                },
            );
        }
    }
}

#[cfg(test)]
mod tests;
