//! The policy networks' forward pass: a small multilayer perceptron (tanh
//! hidden layers, linear output) in plain f64, allocation-free once its
//! workspace has grown, and its f32 copy for flight ([`MlpF32`]). Training (Glorot initialisation,
//! backpropagation, Adam) is the learning crate's.
//!
//! Why hand-written: the networks are tiny, inference must be a plain
//! allocation-free forward pass of a few µs inside the flight loop, and a
//! tensor framework would add a large dependency for matrix-vector
//! products of size 64.

/// Parameters of an MLP, flat: per layer, the weight matrix (row-major,
/// out × in) then the bias.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    pub params: Vec<f64>,
}

/// Per-sample activations of [`Mlp::forward`], reused across calls (the
/// learning crate's backward pass reads them).
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    /// Layer outputs, input first (post-activation for hidden layers).
    acts: Vec<Vec<f64>>,
}

impl Workspace {
    /// The last forward pass's layer outputs, input first.
    pub fn layer_outputs(&self) -> &[Vec<f64>] {
        &self.acts
    }
}

impl Mlp {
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

    /// Forward pass of one sample; `ws` keeps the activations (for a
    /// backward pass) and is reused: no allocation once it has grown.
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
}

/// Outputs computed together by [`MlpF32::forward`]: one block's partial
/// sums stay in vector registers while every input is added in.
const BLOCK: usize = 8;

/// The same network in f32 for flight inference ([`MlpF32::forward`]).
/// Each layer's outputs are taken [`BLOCK`] at a time; a block's weights
/// are stored input by input ([`BLOCK`] contiguous values per input, zero
/// past the last output), so the block is a sum of input-scaled weight
/// vectors: independent lanes the compiler vectorises, with no horizontal
/// sums. The hidden layers' tanh is a branch-free rational function. Its
/// logits differ from the f64 network's by rounding only
/// (`forward_f32_matches_f64`); the greedy actions were identical on the
/// held-out missions (BENCHMARKS.md, *Inference*).
#[derive(Debug, Clone, PartialEq)]
pub struct MlpF32 {
    sizes: Vec<usize>,
    /// Per layer: weights block × in × [`BLOCK`], and the bias padded to
    /// whole blocks.
    layers: Vec<(Vec<f32>, Vec<f32>)>,
}

/// Scratch of [`MlpF32::forward`]: two activation buffers and the logits in
/// f64. No allocation once grown.
#[derive(Debug, Clone, Default)]
pub struct Workspace32 {
    a: Vec<f32>,
    b: Vec<f32>,
    out: Vec<f64>,
}

/// tanh in f32 to within 5e-7 (`tanh_f32_matches_f64_tanh`): the odd
/// degree-13 / even degree-6 rational minimax approximation on
/// [−7.905, 7.905] of Eigen's `generic_fast_tanh_float`; beyond, ±1 in f32.
#[inline]
fn tanh_f32(x: f32) -> f32 {
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    // Plain multiply-adds: `mul_add` is a libm call without the FMA target feature.
    let p = x2 * -2.760_768_5e-16 + 2.000_188e-13;
    let p = x2 * p + -8.604_672e-11;
    let p = x2 * p + 5.122_297e-8;
    let p = x2 * p + 1.485_722_4e-5;
    let p = x2 * p + 6.372_619_3e-4;
    let p = x2 * p + 4.893_524_6e-3;
    let q = x2 * 1.198_258_4e-6 + 1.185_347e-4;
    let q = x2 * q + 2.268_434_6e-3;
    let q = x2 * q + 4.893_525e-3;
    x * p / q
}

impl MlpF32 {
    /// The f32 copy of `net`.
    pub fn new(net: &Mlp) -> Self {
        let mut layers = Vec::with_capacity(net.sizes.len() - 1);
        let mut off = 0;
        for w in net.sizes.windows(2) {
            let (n_in, n_out) = (w[0], w[1]);
            let blocks = n_out.div_ceil(BLOCK);
            let mut wb = vec![0f32; blocks * n_in * BLOCK];
            let mut bias = vec![0f32; blocks * BLOCK];
            let biases = &net.params[off + n_in * n_out..off + n_in * n_out + n_out];
            for (o, (b, &b64)) in bias.iter_mut().zip(biases).enumerate() {
                let (blk, lane) = (o / BLOCK, o % BLOCK);
                for i in 0..n_in {
                    wb[(blk * n_in + i) * BLOCK + lane] = net.params[off + o * n_in + i] as f32;
                }
                *b = b64 as f32;
            }
            off += n_in * n_out + n_out;
            layers.push((wb, bias));
        }
        Self {
            sizes: net.sizes.clone(),
            layers,
        }
    }

    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Forward pass of one sample (`x` cut or zero-padded to the input
    /// size); the logits, widened to f64. No allocation once `ws` has grown.
    pub fn forward<'w>(&self, x: &[f64], ws: &'w mut Workspace32) -> &'w [f64] {
        let n_in = self.sizes[0];
        ws.a.clear();
        ws.a.extend(x.iter().take(n_in).map(|&v| v as f32));
        ws.a.resize(n_in, 0.0);
        let last = self.layers.len() - 1;
        for (l, (wb, bias)) in self.layers.iter().enumerate() {
            let n_in = ws.a.len();
            ws.b.clear();
            for (blk_w, blk_b) in wb.chunks_exact(n_in * BLOCK).zip(bias.chunks_exact(BLOCK)) {
                let mut acc = [0f32; BLOCK];
                acc.copy_from_slice(blk_b);
                for (w, &xi) in blk_w.chunks_exact(BLOCK).zip(&ws.a) {
                    for k in 0..BLOCK {
                        acc[k] += w[k] * xi;
                    }
                }
                if l < last {
                    for z in acc.iter_mut() {
                        *z = tanh_f32(*z);
                    }
                }
                ws.b.extend_from_slice(&acc);
            }
            // The padded outputs are not the next layer's inputs.
            ws.b.truncate(self.sizes[l + 1]);
            std::mem::swap(&mut ws.a, &mut ws.b);
        }
        ws.out.clear();
        ws.out.extend(ws.a.iter().map(|&z| f64::from(z)));
        &ws.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_matches_a_hand_computed_network() {
        // 2 → 2 (tanh) → 1: W1 = [[1, 2], [−1, 0.5]], b1 = [0.1, −0.2], W2 = [[3, −1]], b2 = [0.5].
        let net = Mlp::from_parts(
            &[2, 2, 1],
            vec![1.0, 2.0, -1.0, 0.5, 0.1, -0.2, 3.0, -1.0, 0.5],
        )
        .unwrap();
        let x = [0.3, -0.4];
        let h = [(0.3f64 - 0.8 + 0.1).tanh(), (-0.3f64 - 0.2 - 0.2).tanh()];
        let mut ws = Workspace::default();
        let y = net.forward(&x, &mut ws)[0];
        assert!((y - (3.0 * h[0] - h[1] + 0.5)).abs() < 1e-15);
        assert_eq!(ws.layer_outputs().len(), 3);
    }

    #[test]
    fn tanh_f32_matches_f64_tanh() {
        let (mut worst_abs, mut worst_rel) = (0f64, 0f64);
        for k in -200_000..=200_000 {
            let x = k as f32 * 1e-4;
            let t = f64::from(x).tanh();
            let e = (f64::from(tanh_f32(x)) - t).abs();
            worst_abs = worst_abs.max(e);
            if x != 0.0 {
                worst_rel = worst_rel.max(e / t.abs());
            }
        }
        assert!(worst_abs < 5e-7, "absolute error {worst_abs}");
        assert!(worst_rel < 1e-6, "relative error {worst_rel}");
        assert_eq!(tanh_f32(0.0), 0.0);
        assert!((tanh_f32(50.0) - 1.0).abs() < 1e-6 && (tanh_f32(-50.0) + 1.0).abs() < 1e-6);
        assert!(tanh_f32(f32::NAN).is_nan());
    }

    #[test]
    fn forward_f32_matches_f64() {
        // A 14 → 64 → 64 → 15 network (the NNCS's shape) with scrambled weights.
        let sizes = [14, 64, 64, 15];
        let params: Vec<f64> = (0..Mlp::param_count(&sizes))
            .map(|k| ((k as f64 * 0.618_034).fract() - 0.5) * 0.4)
            .collect();
        let net = Mlp::from_parts(&sizes, params).unwrap();
        let net32 = MlpF32::new(&net);
        let (mut ws, mut ws32) = (Workspace::default(), Workspace32::default());
        for s in 0..100 {
            let x: Vec<f64> = (0..14)
                .map(|i| ((s * 14 + i) as f64 * 0.377).sin() * 3.0)
                .collect();
            let y = net.forward(&x, &mut ws).to_vec();
            let y32 = net32.forward(&x, &mut ws32);
            assert_eq!(y32.len(), 15);
            for (a, b) in y.iter().zip(y32) {
                assert!((a - b).abs() < 1e-4 * (1.0 + a.abs()), "{a} vs {b}");
            }
        }
        // A short input is zero-padded, as in `Mlp::forward`.
        let y = net.forward(&[1.0, 2.0], &mut ws).to_vec();
        let y32 = net32.forward(&[1.0, 2.0], &mut ws32);
        assert!((y[0] - y32[0]).abs() < 1e-4);
    }

    #[test]
    fn unusable_parts_are_refused() {
        assert!(Mlp::from_parts(&[2, 1], vec![0.0; 2]).is_none());
        assert!(Mlp::from_parts(&[2, 1], vec![f64::NAN, 0.0, 0.0]).is_none());
        assert!(Mlp::from_parts(&[2], vec![]).is_none());
        assert_eq!(Mlp::param_count(&[13, 64, 27]), 13 * 64 + 64 + 64 * 27 + 27);
    }
}
