//! The weighted slack QP solved exactly by the dual active-set method of
//! Goldfarb and Idnani (1983).

use super::HalfSpace;
use nalgebra::{Matrix3, Vector3};

/// Why the active-set solver stopped without an answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActiveSetError {
    /// A certificate of infeasibility: the hard rows have no common point.
    Infeasible,
    /// Iteration limit or a numerically singular step (clarabel takes over).
    NoProgress,
}

/// Exact solver of the weighted slack QP
/// min ‖u − u_des‖² + Σ wᵢδᵢ² s.t. gᵢ·u + δᵢ ≥ bᵢ, δᵢ ≥ 0 (δᵢ ≡ 0 for hard rows).
///
/// With y = (u, √w δ) the problem is the Euclidean projection of
/// y₀ = (u_des, 0) onto a polytope in 3 + k dimensions, solved by the dual
/// active-set method of Goldfarb and Idnani (1983) for an identity Hessian:
/// start at the unconstrained minimum, add the most violated row, step
/// along the projection of its normal onto the null space of the active
/// normals, and drop an active row whose multiplier would turn negative.
/// Finite, exact up to rounding, and allocation-free once its buffers have
/// grown.
#[derive(Debug, Default)]
pub struct ActiveSet {
    n: usize,
    /// Row normals in y-space, row-major m × n.
    a: Vec<f64>,
    b: Vec<f64>,
    y0: Vec<f64>,
    y: Vec<f64>,
    act: Vec<usize>,
    lam: Vec<f64>,
    /// Cholesky factor of the active normals' Gram matrix (|A| × |A|, row-major).
    chol: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    tmp: Vec<f64>,
}

const AS_TOL: f64 = 1e-11;

impl ActiveSet {
    /// Returns u.
    pub fn solve(
        &mut self,
        u_des: &Vector3<f64>,
        rows: &[HalfSpace],
    ) -> Result<Vector3<f64>, ActiveSetError> {
        self.build(u_des, rows);
        let m = self.b.len();
        let n = self.n;
        let max_iter = 10 * (m + n) + 20;
        self.act.clear();
        self.lam.clear();
        let mut iter = 0;
        loop {
            // Most violated row, relative to its normal's length.
            let mut p = usize::MAX;
            let mut worst = 0.0;
            for i in 0..m {
                if self.act.contains(&i) {
                    continue;
                }
                let (s, norm) = self.residual(i);
                let v = -s / norm.max(1e-300);
                if s < -AS_TOL * (1.0 + self.b[i].abs()) && v > worst {
                    worst = v;
                    p = i;
                }
            }
            if p == usize::MAX {
                // Certify the answer: every row holds, the active rows as
                // equalities, and no multiplier is negative (with
                // y = y₀ + Nλ by construction these are the KKT conditions,
                // so the point is the optimum). Rounding in an
                // ill-conditioned active set fails this, and clarabel takes over.
                let lam_scale = self.lam.iter().fold(1.0f64, |a, l| a.max(l.abs()));
                let ok = (0..m).all(|i| {
                    let (s, norm) = self.residual(i);
                    // Rounding in y grows with the multipliers (y = y₀ + Nλ).
                    let tol = 1e-9 * (1.0 + self.b[i].abs()) * norm.max(1.0) + 1e-14 * lam_scale;
                    s >= -tol && (!self.act.contains(&i) || s <= tol)
                }) && self.lam.iter().all(|&l| l >= -1e-9 * lam_scale);
                return if ok {
                    Ok(self
                        .refine(rows)
                        .unwrap_or(Vector3::new(self.y[0], self.y[1], self.y[2])))
                } else {
                    Err(ActiveSetError::NoProgress)
                };
            }
            let mut lam_p = 0.0;
            loop {
                iter += 1;
                if iter > max_iter {
                    return Err(ActiveSetError::NoProgress);
                }
                if !self.directions(p) {
                    return Err(ActiveSetError::NoProgress);
                }
                let zz: f64 = self.z.iter().map(|x| x * x).sum();
                let ap_norm2: f64 = self.a[p * n..(p + 1) * n].iter().map(|x| x * x).sum();
                // Partial step: the first active multiplier to reach zero.
                let mut t1 = f64::INFINITY;
                let mut k_drop = usize::MAX;
                for (j, (&rj, &lj)) in self.r.iter().zip(&self.lam).enumerate() {
                    if rj > 1e-14 {
                        let t = lj / rj;
                        if t < t1 {
                            t1 = t;
                            k_drop = j;
                        }
                    }
                }
                let (s_p, _) = self.residual(p);
                // Full step: makes row p active.
                let t2 = if zz > 1e-20 * ap_norm2.max(1e-300) {
                    -s_p / zz
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    // −a_p lies in the cone of the active normals.
                    return Err(ActiveSetError::Infeasible);
                }
                for (l, &rj) in self.lam.iter_mut().zip(&self.r) {
                    *l -= t * rj;
                }
                lam_p += t;
                if t2.is_finite() {
                    for (y, &z) in self.y.iter_mut().zip(&self.z) {
                        *y += t * z;
                    }
                }
                if t2 <= t1 {
                    self.act.push(p);
                    self.lam.push(lam_p);
                    // Recompute y from the active set directly, so rounding
                    // does not accumulate over the incremental steps.
                    if !self.refit() {
                        return Err(ActiveSetError::NoProgress);
                    }
                    break;
                }
                self.act.remove(k_drop);
                self.lam.remove(k_drop);
            }
        }
    }

    /// y = y₀ + Nλ with NᵀN λ = b_A − Nᵀy₀: the minimiser with the
    /// active rows held as equalities.
    fn refit(&mut self) -> bool {
        let n = self.n;
        let q = self.act.len();
        if !self.factor() {
            return false;
        }
        self.tmp.clear();
        for &i in &self.act {
            let ai = &self.a[i * n..(i + 1) * n];
            let d: f64 = ai.iter().zip(&self.y0).map(|(a, y)| a * y).sum();
            self.tmp.push(self.b[i] - d);
        }
        self.chol_solve();
        self.y.clear();
        self.y.extend_from_slice(&self.y0);
        for j in 0..q {
            let i = self.act[j];
            let l = self.r[j];
            for (y, a) in self.y.iter_mut().zip(&self.a[i * n..(i + 1) * n]) {
                *y += l * a;
            }
            self.lam[j] = l;
        }
        self.y.iter().all(|x| x.is_finite())
    }

    /// Cholesky factor of the active normals' Gram matrix; false if singular.
    fn factor(&mut self) -> bool {
        let n = self.n;
        let q = self.act.len();
        let a = &self.a;
        let dot = |i: usize, j: usize| -> f64 {
            a[i * n..(i + 1) * n]
                .iter()
                .zip(&a[j * n..(j + 1) * n])
                .map(|(x, y)| x * y)
                .sum()
        };
        self.chol.clear();
        self.chol.resize(q * q, 0.0);
        for i in 0..q {
            for j in 0..=i {
                let mut s = dot(self.act[i], self.act[j]);
                for k in 0..j {
                    s -= self.chol[i * q + k] * self.chol[j * q + k];
                }
                if i == j {
                    let scale = dot(self.act[i], self.act[i]);
                    if s <= 1e-12 * scale.max(1e-300) {
                        return false;
                    }
                    self.chol[i * q + i] = s.sqrt();
                } else {
                    self.chol[i * q + j] = s / self.chol[j * q + j];
                }
            }
        }
        true
    }

    /// r = (L Lᵀ)⁻¹ tmp (tmp is overwritten).
    fn chol_solve(&mut self) {
        let q = self.act.len();
        for i in 0..q {
            let mut s = self.tmp[i];
            for k in 0..i {
                s -= self.chol[i * q + k] * self.tmp[k];
            }
            self.tmp[i] = s / self.chol[i * q + i];
        }
        self.r.clear();
        self.r.resize(q, 0.0);
        for i in (0..q).rev() {
            let mut s = self.tmp[i];
            for k in (i + 1)..q {
                s -= self.chol[k * q + i] * self.r[k];
            }
            self.r[i] = s / self.chol[i * q + i];
        }
    }

    /// Re-solve u from the identified active set in the original 3-D
    /// variables, which avoids the large cancelling multipliers of heavy
    /// slack weights: relaxed soft rows V enter the objective
    /// ‖u − u_des‖² + Σ_V wᵢ(bᵢ − gᵢ·u)², rows held exactly (active hard
    /// rows, soft rows active with zero slack) are equalities. KKT system
    /// [Q Gᵀ; G 0][u; ν] = [c; b] with Q = I + Σ_V wᵢgᵢgᵢᵀ, c = u_des + Σ_V wᵢbᵢgᵢ.
    fn refine(&self, rows: &[HalfSpace]) -> Option<Vector3<f64>> {
        let m0 = rows.len();
        let mut q = Matrix3::identity();
        let mut c = Vector3::new(self.y0[0], self.y0[1], self.y0[2]);
        let mut eq = [0usize; 3];
        let mut ne = 0;
        let mut s = 0;
        for (i, r) in rows.iter().enumerate() {
            let active = self.act.contains(&i);
            let relaxed = match r.slack_weight {
                Some(w) => {
                    let zero_slack = self.act.contains(&(m0 + s));
                    s += 1;
                    if active && !zero_slack {
                        q += r.g * r.g.transpose() * w;
                        c += r.g * (w * r.b);
                        true
                    } else {
                        false
                    }
                }
                None => false,
            };
            if active && !relaxed {
                if ne == 3 {
                    return None;
                }
                eq[ne] = i;
                ne += 1;
            }
        }
        let mut kkt = nalgebra::Matrix6::<f64>::identity();
        let mut rhs = nalgebra::Vector6::<f64>::zeros();
        kkt.fixed_view_mut::<3, 3>(0, 0).copy_from(&q);
        rhs.fixed_rows_mut::<3>(0).copy_from(&c);
        for (k, &i) in eq[..ne].iter().enumerate() {
            let g = rows[i].g;
            kkt[(3 + k, 3 + k)] = 0.0;
            for j in 0..3 {
                kkt[(3 + k, j)] = g[j];
                kkt[(j, 3 + k)] = g[j];
            }
            rhs[3 + k] = rows[i].b;
        }
        let x = kkt.lu().solve(&rhs)?;
        let u = Vector3::new(x[0], x[1], x[2]);
        u.iter().all(|v| v.is_finite()).then_some(u)
    }

    /// aᵢ·y − bᵢ and ‖aᵢ‖.
    fn residual(&self, i: usize) -> (f64, f64) {
        let n = self.n;
        let ai = &self.a[i * n..(i + 1) * n];
        let dot: f64 = ai.iter().zip(&self.y).map(|(a, y)| a * y).sum();
        let norm = ai.iter().map(|x| x * x).sum::<f64>().sqrt();
        (dot - self.b[i], norm)
    }

    /// r = (NᵀN)⁻¹Nᵀa_p and z = a_p − N r for the active normals N.
    /// False if their Gram matrix is numerically singular.
    fn directions(&mut self, p: usize) -> bool {
        let n = self.n;
        if !self.factor() {
            return false;
        }
        self.tmp.clear();
        for &i in &self.act {
            let d: f64 = self.a[i * n..(i + 1) * n]
                .iter()
                .zip(&self.a[p * n..(p + 1) * n])
                .map(|(x, y)| x * y)
                .sum();
            self.tmp.push(d);
        }
        self.chol_solve();
        self.z.clear();
        self.z.extend_from_slice(&self.a[p * n..(p + 1) * n]);
        for (j, &i) in self.act.iter().enumerate() {
            let rj = self.r[j];
            for (z, x) in self.z.iter_mut().zip(&self.a[i * n..(i + 1) * n]) {
                *z -= rj * x;
            }
        }
        self.r.iter().all(|x| x.is_finite()) && self.z.iter().all(|x| x.is_finite())
    }

    /// The problem in y = (u, √w δ) coordinates: each row gᵢ·u + δᵢ ≥ bᵢ
    /// becomes (gᵢ, eᵢ/√wᵢ)·y ≥ bᵢ, plus one row δᵢ ≥ 0 per soft row.
    fn build(&mut self, u_des: &Vector3<f64>, rows: &[HalfSpace]) {
        let k = rows.iter().filter(|r| r.slack_weight.is_some()).count();
        let n = 3 + k;
        self.n = n;
        let m = rows.len() + k;
        self.a.clear();
        self.a.resize(m * n, 0.0);
        self.b.clear();
        let mut s = 0;
        for (i, r) in rows.iter().enumerate() {
            self.a[i * n..i * n + 3].copy_from_slice(r.g.as_slice());
            self.b.push(r.b);
            if let Some(w) = r.slack_weight {
                self.a[i * n + 3 + s] = 1.0 / w.max(1e-300).sqrt();
                self.a[(rows.len() + s) * n + 3 + s] = 1.0;
                s += 1;
            }
        }
        self.b.resize(m, 0.0);
        self.y0.clear();
        self.y0.extend(u_des.iter());
        self.y0.resize(n, 0.0);
        self.y.clear();
        self.y.extend_from_slice(&self.y0);
    }
}
