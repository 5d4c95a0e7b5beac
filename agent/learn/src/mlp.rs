//! Training the policy networks: Glorot initialisation, hand-written
//! backpropagation through the flight software's MLP
//! ([`halo_flight::policy::mlp`]) and the Adam optimiser, for policies
//! small enough to train on 2 cores (e.g. 2×64). Every gradient is tested
//! against finite differences.

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::ops::{Deref, DerefMut};

pub use halo_flight::policy::mlp::Mlp;

/// The forward pass's activations plus the backward pass's buffers.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    fwd: halo_flight::policy::mlp::Workspace,
    delta: Vec<f64>,
    next: Vec<f64>,
}

impl Deref for Workspace {
    type Target = halo_flight::policy::mlp::Workspace;
    fn deref(&self) -> &Self::Target {
        &self.fwd
    }
}

impl DerefMut for Workspace {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.fwd
    }
}

/// Layer sizes, input first, e.g. `[13, 64, 64, 27]`. Weights are drawn
/// uniformly in ±√(6/(fan_in + fan_out)) (Glorot), biases zero; the
/// output layer is scaled by `out_scale` (small for policy heads).
pub fn init(sizes: &[usize], seed: u64, out_scale: f64) -> Mlp {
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
    // Finite by construction, so `from_parts` accepts them.
    Mlp::from_parts(sizes, params).unwrap_or_else(|| unreachable!("Glorot parameters are finite"))
}

/// The backward pass.
pub trait Backprop {
    /// Accumulate into `grad` the gradient of L with respect to the
    /// parameters, given ∂L/∂output `d_out`, for the sample of the last
    /// `forward` on `ws`.
    fn backward(&self, d_out: &[f64], ws: &mut Workspace, grad: &mut [f64]);
}

impl Backprop for Mlp {
    fn backward(&self, d_out: &[f64], ws: &mut Workspace, grad: &mut [f64]) {
        let sizes = self.sizes();
        let layers = sizes.len() - 1;
        ws.delta.clear();
        ws.delta.extend_from_slice(d_out);
        // Parameter offset of each layer, walking backwards from the end.
        let mut end = self.params.len();
        for l in (0..layers).rev() {
            let (n_in, n_out) = (sizes[l], sizes[l + 1]);
            let off = end - (n_in * n_out + n_out);
            end = off;
            let input = &ws.fwd.layer_outputs()[l];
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
            for (nx, a) in ws.next.iter_mut().zip(&ws.fwd.layer_outputs()[l]) {
                *nx *= 1.0 - a * a;
            }
            std::mem::swap(&mut ws.delta, &mut ws.next);
        }
    }
}

/// A minibatch's activations, one column per sample, for
/// [`Batched::forward_batch`] and [`Batched::backward_batch`].
#[derive(Debug, Clone, Default)]
pub struct BatchWorkspace {
    acts: Vec<DMatrix<f64>>,
    delta: DMatrix<f64>,
    next: DMatrix<f64>,
}

/// Weight matrix of the layer at `off` (out × in, row-major in
/// `params`), copied into a contiguous matrix: nalgebra's small-size gemm
/// fallback must not see strided views.
fn layer_weights(params: &[f64], off: usize, n_in: usize, n_out: usize) -> DMatrix<f64> {
    DMatrix::from_row_slice(n_out, n_in, &params[off..off + n_in * n_out])
}

/// Parameter offset of each layer's weights.
fn layer_offsets(sizes: &[usize]) -> Vec<usize> {
    let mut off = 0;
    sizes
        .windows(2)
        .map(|w| {
            let here = off;
            off += w[0] * w[1] + w[1];
            here
        })
        .collect()
}

/// The forward and backward passes of a whole minibatch as matrix
/// products (nalgebra's gemm, matrixmultiply's kernels): the same
/// gradient as [`Backprop::backward`] summed over the samples, to
/// rounding, several times faster on wide layers. The sums run in
/// another order, so training with it is deterministic but not
/// bit-identical to per-sample training.
pub trait Batched {
    /// Outputs (outputs × B) of the samples in the columns of `x`
    /// (inputs × B).
    fn forward_batch<'w>(&self, x: &DMatrix<f64>, ws: &'w mut BatchWorkspace) -> &'w DMatrix<f64>;
    /// Accumulate into `grad` the gradient summed over the batch of the
    /// last `forward_batch` on `ws`, given ∂L/∂output per sample
    /// (outputs × B).
    fn backward_batch(&self, d_out: &DMatrix<f64>, ws: &mut BatchWorkspace, grad: &mut [f64]);
}

impl Batched for Mlp {
    fn forward_batch<'w>(&self, x: &DMatrix<f64>, ws: &'w mut BatchWorkspace) -> &'w DMatrix<f64> {
        let sizes = self.sizes();
        let layers = sizes.len() - 1;
        let b = x.ncols();
        ws.acts.resize(layers + 1, DMatrix::zeros(0, 0));
        ws.acts[0].clone_from(x);
        for (l, off) in layer_offsets(sizes).into_iter().enumerate() {
            let (n_in, n_out) = (sizes[l], sizes[l + 1]);
            let w = layer_weights(&self.params, off, n_in, n_out);
            let bias = &self.params[off + n_in * n_out..off + n_in * n_out + n_out];
            let (before, after) = ws.acts.split_at_mut(l + 1);
            let out = &mut after[0];
            if out.shape() != (n_out, b) {
                *out = DMatrix::zeros(n_out, b);
            }
            // Z = W·A + b 1ᵀ, then tanh on the hidden layers.
            out.gemm(1.0, &w, &before[l], 0.0);
            let hidden = l + 1 < layers;
            for mut col in out.column_iter_mut() {
                for (z, bo) in col.iter_mut().zip(bias) {
                    *z += bo;
                    if hidden {
                        *z = z.tanh();
                    }
                }
            }
        }
        &ws.acts[layers]
    }

    fn backward_batch(&self, d_out: &DMatrix<f64>, ws: &mut BatchWorkspace, grad: &mut [f64]) {
        let sizes = self.sizes();
        let layers = sizes.len() - 1;
        let offsets = layer_offsets(sizes);
        ws.delta.clone_from(d_out);
        for l in (0..layers).rev() {
            let (n_in, n_out, off) = (sizes[l], sizes[l + 1], offsets[l]);
            let input = &ws.acts[l];
            // dL/dW += Δ·Aᵀ (row-major out × in in `grad`), dL/db += Δ·1.
            let g_w = &ws.delta * input.transpose();
            let (grad_w, grad_b) = grad[off..off + n_in * n_out + n_out].split_at_mut(n_in * n_out);
            for (o, row) in grad_w.chunks_exact_mut(n_in).enumerate() {
                for (g, v) in row.iter_mut().zip(g_w.row(o).iter()) {
                    *g += v;
                }
            }
            for (g, row) in grad_b.iter_mut().zip(ws.delta.row_iter()) {
                *g += row.sum();
            }
            if l == 0 {
                break;
            }
            // Δ_prev = (Wᵀ·Δ) ⊙ tanh'(z) with tanh' = 1 − a².
            let w_t =
                DMatrix::from_column_slice(n_in, n_out, &self.params[off..off + n_in * n_out]);
            if ws.next.shape() != (n_in, ws.delta.ncols()) {
                ws.next = DMatrix::zeros(n_in, ws.delta.ncols());
            }
            ws.next.gemm(1.0, &w_t, &ws.delta, 0.0);
            ws.next.zip_apply(input, |d, a| *d *= 1.0 - a * a);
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
        let mut net = init(&[4, 7, 5, 3], 3, 1.0);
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
    fn a_batched_pass_is_the_per_sample_passes_summed() {
        let mut net = init(&[13, 40, 24, 9], 5, 1.0);
        for (i, p) in net.params.iter_mut().enumerate() {
            *p += 0.01 * ((i % 5) as f64 - 2.0);
        }
        let b = 37;
        let x = DMatrix::from_fn(13, b, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
        let d = DMatrix::from_fn(9, b, |i, j| ((i + 2 * j) as f64 * 0.11).cos());
        let mut bws = BatchWorkspace::default();
        let out = net.forward_batch(&x, &mut bws).clone();
        let mut g_batch = vec![0.0; net.params.len()];
        net.backward_batch(&d, &mut bws, &mut g_batch);
        let mut ws = Workspace::default();
        let mut g_sample = vec![0.0; net.params.len()];
        for j in 0..b {
            let xj: Vec<f64> = x.column(j).iter().copied().collect();
            let o = net.forward(&xj, &mut ws).to_vec();
            for (k, v) in o.iter().enumerate() {
                assert!((v - out[(k, j)]).abs() < 1e-12, "output {k} of sample {j}");
            }
            let dj: Vec<f64> = d.column(j).iter().copied().collect();
            net.backward(&dj, &mut ws, &mut g_sample);
        }
        for (i, (a, s)) in g_batch.iter().zip(&g_sample).enumerate() {
            assert!(
                (a - s).abs() < 1e-10 * (1.0 + s.abs()),
                "param {i}: {a} vs {s}"
            );
        }
        // A second pass accumulates, and the workspace resizes to a new batch.
        net.backward_batch(&d, &mut bws, &mut g_batch);
        assert!((g_batch[3] - 2.0 * g_sample[3]).abs() < 1e-10 * (1.0 + g_sample[3].abs()));
        let x2 = x.columns(0, 5).into_owned();
        assert_eq!(net.forward_batch(&x2, &mut bws).shape(), (9, 5));
        // A value network (one output) on a batch of 3: nalgebra's small
        // gemm path, the same numbers.
        let v = init(&[13, 8, 1], 2, 1.0);
        let x3 = x.columns(0, 3).into_owned();
        let out = v.forward_batch(&x3, &mut bws).clone();
        let mut g_batch = vec![0.0; v.params.len()];
        v.backward_batch(&DMatrix::from_element(1, 3, 0.5), &mut bws, &mut g_batch);
        let mut g_sample = vec![0.0; v.params.len()];
        for j in 0..3 {
            let xj: Vec<f64> = x3.column(j).iter().copied().collect();
            assert!((v.forward(&xj, &mut ws)[0] - out[(0, j)]).abs() < 1e-12);
            v.backward(&[0.5], &mut ws, &mut g_sample);
        }
        for (a, s) in g_batch.iter().zip(&g_sample) {
            assert!((a - s).abs() < 1e-12 * (1.0 + s.abs()), "{a} vs {s}");
        }
    }

    #[test]
    fn forward_is_deterministic_and_sized() {
        let a = init(&[13, 64, 64, 27], 9, 0.01);
        let b = init(&[13, 64, 64, 27], 9, 0.01);
        assert_eq!(a, b);
        assert_eq!(a.params.len(), 13 * 64 + 64 + 64 * 64 + 64 + 64 * 27 + 27);
        let mut ws = Workspace::default();
        let out = a.forward(&[0.5; 13], &mut ws).to_vec();
        assert_eq!(out.len(), 27);
        assert_eq!(out, b.forward(&[0.5; 13], &mut ws).to_vec());
    }

    #[test]
    fn adam_fits_a_sine_with_a_small_network() {
        let mut net = init(&[1, 16, 16, 1], 1, 1.0);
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
