//! The policy networks' forward pass: a small multilayer perceptron (tanh
//! hidden layers, linear output) in plain f64, allocation-free once its
//! workspace has grown. Training (Glorot initialisation,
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
    fn unusable_parts_are_refused() {
        assert!(Mlp::from_parts(&[2, 1], vec![0.0; 2]).is_none());
        assert!(Mlp::from_parts(&[2, 1], vec![f64::NAN, 0.0, 0.0]).is_none());
        assert!(Mlp::from_parts(&[2], vec![]).is_none());
        assert_eq!(Mlp::param_count(&[13, 64, 27]), 13 * 64 + 64 + 64 * 27 + 27);
    }
}
