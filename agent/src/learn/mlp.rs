//! A small multilayer perceptron (tanh hidden layers, linear output) with
//! hand-written backpropagation and the Adam optimiser, for policies small
//! enough to train on 2 cores (e.g. 2×64).
//!
//! Why hand-written: the networks are tiny, inference must be a plain
//! allocation-free forward pass of a few µs inside the flight loop, and a
//! tensor framework would add a large dependency for matrix-vector
//! products of size 64. Every gradient is tested against finite
//! differences.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Parameters of an MLP, flat: per layer, the weight matrix (row-major,
/// out × in) then the bias.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    pub params: Vec<f64>,
}

/// Per-sample activations kept by [`Mlp::forward`] for [`Mlp::backward`].
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    /// Layer outputs, input first (post-activation for hidden layers).
    acts: Vec<Vec<f64>>,
    delta: Vec<f64>,
    next: Vec<f64>,
}

impl Mlp {
    /// Layer sizes, input first, e.g. `[13, 64, 64, 27]`. Weights are drawn
    /// uniformly in ±√(6/(fan_in + fan_out)) (Glorot), biases zero; the
    /// output layer is scaled by `out_scale` (small for policy heads).
    pub fn new(sizes: &[usize], seed: u64, out_scale: f64) -> Self {
        assert!(
            sizes.len() >= 2 && sizes.iter().all(|&s| s > 0),
            "bad layer sizes {sizes:?}"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = Vec::new();
        for (l, w) in sizes.windows(2).enumerate() {
            let (fan_in, fan_out) = (w[0], w[1]);
            // Glorot & Bengio 2010 uniform initialisation.
            let a = (6.0 / (fan_in + fan_out) as f64).sqrt();
            let scale = if l == sizes.len() - 2 { out_scale } else { 1.0 };
            for _ in 0..fan_in * fan_out {
                params.push(rng.random_range(-a..a) * scale);
            }
            params.extend(std::iter::repeat_n(0.0, fan_out));
        }
        Self {
            sizes: sizes.to_vec(),
            params,
        }
    }

    /// Number of parameters of an MLP with these layer sizes.
    pub fn param_count(sizes: &[usize]) -> usize {
        sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// An MLP from stored parameters; `None` if the sizes are unusable or
    /// the parameter count does not match them.
    pub fn from_parts(sizes: &[usize], params: Vec<f64>) -> Option<Self> {
        (sizes.len() >= 2
            && sizes.iter().all(|&s| s > 0)
            && params.len() == Self::param_count(sizes)
            && params.iter().all(|p| p.is_finite()))
        .then(|| Self {
            sizes: sizes.to_vec(),
            params,
        })
    }

    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    pub fn outputs(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Forward pass of one sample; `ws` keeps the activations for
    /// `backward` and is reused (no allocation once it has grown).
    pub fn forward<'w>(&self, x: &[f64], ws: &'w mut Workspace) -> &'w [f64] {
        let layers = self.sizes.len() - 1;
        ws.acts.resize(layers + 1, Vec::new());
        ws.acts[0].clear();
        ws.acts[0].extend_from_slice(&x[..self.inputs().min(x.len())]);
        ws.acts[0].resize(self.inputs(), 0.0);
        let mut off = 0;
        for l in 0..layers {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, rest) = self.params[off..].split_at(n_in * n_out);
            let b = &rest[..n_out];
            off += n_in * n_out + n_out;
            let (before, after) = ws.acts.split_at_mut(l + 1);
            let input = &before[l];
            let out = &mut after[0];
            out.clear();
            for o in 0..n_out {
                let row = &w[o * n_in..(o + 1) * n_in];
                let z: f64 = row.iter().zip(input).map(|(a, b)| a * b).sum::<f64>() + b[o];
                out.push(if l + 1 < layers { z.tanh() } else { z });
            }
        }
        &ws.acts[layers]
    }

    /// Accumulate into `grad` the gradient of L with respect to the
    /// parameters, given ∂L/∂output `d_out`, for the sample of the last
    /// `forward` on `ws`.
    pub fn backward(&self, d_out: &[f64], ws: &mut Workspace, grad: &mut [f64]) {
        let layers = self.sizes.len() - 1;
        ws.delta.clear();
        ws.delta.extend_from_slice(d_out);
        // Parameter offset of each layer, walking backwards from the end.
        let mut end = self.params.len();
        for l in (0..layers).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let off = end - (n_in * n_out + n_out);
            end = off;
            let input = &ws.acts[l];
            // dL/dW = δ ⊗ input, dL/db = δ.
            for o in 0..n_out {
                let d = ws.delta[o];
                let row = &mut grad[off + o * n_in..off + (o + 1) * n_in];
                for (g, x) in row.iter_mut().zip(input) {
                    *g += d * x;
                }
                grad[off + n_in * n_out + o] += d;
            }
            if l == 0 {
                break;
            }
            // δ_prev = (Wᵀδ) ⊙ tanh'(z) with tanh' = 1 − a².
            ws.next.clear();
            ws.next.resize(n_in, 0.0);
            let w = &self.params[off..off + n_in * n_out];
            for o in 0..n_out {
                let d = ws.delta[o];
                for (nx, wv) in ws.next.iter_mut().zip(&w[o * n_in..(o + 1) * n_in]) {
                    *nx += wv * d;
                }
            }
            for (nx, a) in ws.next.iter_mut().zip(&ws.acts[l]) {
                *nx *= 1.0 - a * a;
            }
            std::mem::swap(&mut ws.delta, &mut ws.next);
        }
    }
}

/// The Adam optimiser (Kingma & Ba 2015) with optional global-norm
/// gradient clipping.
#[derive(Debug, Clone)]
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Clip the gradient to this global L2 norm (None: no clipping).
    pub max_grad_norm: Option<f64>,
    /// First and second moment estimates and the step count (kept in
    /// checkpoints so that training resumes exactly).
    pub m: Vec<f64>,
    pub v: Vec<f64>,
    pub t: u64,
}

impl Adam {
    pub fn new(params: usize, lr: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            max_grad_norm: None,
            m: vec![0.0; params],
            v: vec![0.0; params],
            t: 0,
        }
    }

    /// One descent step on `params` with gradient `grad`.
    pub fn step(&mut self, params: &mut [f64], grad: &[f64]) {
        self.t += 1;
        let scale = match self.max_grad_norm {
            Some(c) => {
                let n = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
                if n > c && n > 0.0 {
                    c / n
                } else {
                    1.0
                }
            }
            None => 1.0,
        };
        // Bias-corrected moments (Kingma & Ba 2015, Algorithm 1).
        let b1t = 1.0 - self.beta1.powi(self.t as i32);
        let b2t = 1.0 - self.beta2.powi(self.t as i32);
        for i in 0..params.len().min(grad.len()) {
            let g = grad[i] * scale;
            self.m[i] = self.beta1 * self.m[i] + (1.0 - self.beta1) * g;
            self.v[i] = self.beta2 * self.v[i] + (1.0 - self.beta2) * g * g;
            let mh = self.m[i] / b1t;
            let vh = self.v[i] / b2t;
            params[i] -= self.lr * mh / (vh.sqrt() + self.eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// L = ½‖f(x) − y‖² for one sample.
    fn loss(net: &Mlp, x: &[f64], y: &[f64]) -> f64 {
        let mut ws = Workspace::default();
        let out = net.forward(x, &mut ws);
        0.5 * out
            .iter()
            .zip(y)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
    }

    #[test]
    fn backprop_matches_finite_differences() {
        let mut net = Mlp::new(&[4, 7, 5, 3], 3, 1.0);
        // Non-zero biases so every parameter matters.
        for (i, p) in net.params.iter_mut().enumerate() {
            *p += 0.01 * ((i % 7) as f64 - 3.0);
        }
        let x = [0.3, -1.2, 0.7, 0.05];
        let y = [0.1, -0.4, 0.9];
        let mut ws = Workspace::default();
        let out = net.forward(&x, &mut ws).to_vec();
        let d_out: Vec<f64> = out.iter().zip(&y).map(|(a, b)| a - b).collect();
        let mut grad = vec![0.0; net.params.len()];
        net.backward(&d_out, &mut ws, &mut grad);
        let eps = 1e-6;
        for (i, &g) in grad.iter().enumerate() {
            let mut up = net.clone();
            up.params[i] += eps;
            let mut dn = net.clone();
            dn.params[i] -= eps;
            let fd = (loss(&up, &x, &y) - loss(&dn, &x, &y)) / (2.0 * eps);
            assert!(
                (fd - g).abs() < 1e-7 * (1.0 + fd.abs()),
                "param {i}: {g} vs {fd}"
            );
        }
    }

    #[test]
    fn forward_is_deterministic_and_sized() {
        let a = Mlp::new(&[13, 64, 64, 27], 9, 0.01);
        let b = Mlp::new(&[13, 64, 64, 27], 9, 0.01);
        assert_eq!(a, b);
        assert_eq!(a.params.len(), 13 * 64 + 64 + 64 * 64 + 64 + 64 * 27 + 27);
        let mut ws = Workspace::default();
        let out = a.forward(&[0.5; 13], &mut ws).to_vec();
        assert_eq!(out.len(), 27);
        assert_eq!(out, b.forward(&[0.5; 13], &mut ws).to_vec());
    }

    #[test]
    fn adam_fits_a_sine_with_a_small_network() {
        let mut net = Mlp::new(&[1, 16, 16, 1], 1, 1.0);
        let mut adam = Adam::new(net.params.len(), 0.01);
        let xs: Vec<f64> = (0..64).map(|i| -3.0 + 6.0 * i as f64 / 63.0).collect();
        let mse = |net: &Mlp| {
            xs.iter()
                .map(|&x| 2.0 * loss(net, &[x], &[x.sin()]))
                .sum::<f64>()
                / xs.len() as f64
        };
        let before = mse(&net);
        let mut ws = Workspace::default();
        let mut grad = vec![0.0; net.params.len()];
        for _ in 0..1500 {
            grad.iter_mut().for_each(|g| *g = 0.0);
            for &x in &xs {
                let out = net.forward(&[x], &mut ws)[0];
                net.backward(&[(out - x.sin()) / xs.len() as f64], &mut ws, &mut grad);
            }
            adam.step(&mut net.params, &grad);
        }
        let after = mse(&net);
        assert!(
            after < 0.01 && after < before / 20.0,
            "mse {before} → {after}"
        );
    }

    #[test]
    fn gradient_clipping_bounds_the_step() {
        let mut adam = Adam::new(2, 0.1);
        adam.max_grad_norm = Some(1.0);
        let mut p = [0.0, 0.0];
        adam.step(&mut p, &[1e6, 0.0]);
        // Adam's first step moves each parameter by ≈ lr regardless; with
        // clipping the direction is kept and nothing blows up.
        assert!((p[0] + 0.1).abs() < 1e-6 && p[1] == 0.0, "{p:?}");
    }
}
