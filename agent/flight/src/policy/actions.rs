//! Multi-discrete actions: one categorical head per action component, and
//! one joint index in mixed radix (the layout of every discrete policy).

/// Per-head components of a mixed-radix action index.
pub fn split_action(mut a: usize, heads: &[usize], parts: &mut [usize]) {
    for (k, &h) in heads.iter().enumerate().rev() {
        parts[k] = a % h;
        a /= h;
    }
}

/// The mixed-radix action index of per-head components.
pub fn join_action(parts: &[usize], heads: &[usize]) -> usize {
    parts.iter().zip(heads).fold(0, |acc, (&p, &h)| acc * h + p)
}

/// The most likely action of each head, as one index.
pub fn greedy_action(logits: &[f64], heads: &[usize]) -> usize {
    let mut o = 0;
    let mut a = 0;
    for &h in heads {
        let best = logits[o..o + h]
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.total_cmp(y.1))
            .map(|(i, _)| i)
            .unwrap_or(0);
        a = a * h + best;
        o += h;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_and_join_are_inverse_and_greedy_takes_each_heads_argmax() {
        let heads = [3, 5, 2];
        let mut parts = [0; 3];
        for a in 0..30 {
            split_action(a, &heads, &mut parts);
            assert!(parts.iter().zip(&heads).all(|(p, h)| p < h));
            assert_eq!(join_action(&parts, &heads), a);
        }
        let logits = [0.1, 0.9, 0.0, -1.0, 0.0, 3.0, 0.5, 0.2, 7.0, -7.0];
        assert_eq!(
            greedy_action(&logits, &heads),
            join_action(&[1, 2, 0], &heads)
        );
    }
}
