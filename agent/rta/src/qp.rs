//! The filter's quadratic programs, in thrust space (3 variables).
//!
//! * [`project`]: exact solution of min ‖u − u_des‖² s.t. gᵢ·u ≥ bᵢ by
//!   enumerating active sets of size ≤ 3 and accepting the first KKT point
//!   (feasible, multipliers ≥ 0) — for a strictly convex QP that point is
//!   the global optimum. No allocation; microseconds.
//! * [`Qp::slack_qp`]: the general formulation with one slack per soft
//!   row, min ‖u − u_des‖² + Σ wᵢδᵢ², solved by clarabel with its workspace
//!   cached per problem shape. Used (rank by rank, [`Qp::solve`]) when the
//!   hard-everything problem has no solution, and to cross-check
//!   [`project`] in tests.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// gᵀu ≥ b.
#[derive(Debug, Clone, Copy)]
pub struct HalfSpace {
    pub g: Vector3<f64>,
    pub b: f64,
    /// Slack weight; `None` for a hard row (no slack).
    pub slack_weight: Option<f64>,
}

const FEAS_TOL: f64 = 1e-9;

#[inline]
fn feasible(u: &Vector3<f64>, rows: &[HalfSpace]) -> bool {
    rows.iter()
        .all(|r| r.g.dot(u) >= r.b - FEAS_TOL * (1.0 + r.b.abs()))
}

/// Exact projection of `u_des` onto the polytope of `rows`. Returns the
/// optimum and its active rows, or `None` if the rows have no common point
/// (or only degenerate ones).
pub fn project(
    u_des: &Vector3<f64>,
    rows: &[HalfSpace],
) -> Option<(Vector3<f64>, [usize; 3], usize)> {
    if feasible(u_des, rows) {
        return Some((*u_des, [0; 3], 0));
    }
    // Enumerate with the rows u_des violates first, worst first: the
    // optimum's active set is usually among them, and the first KKT point
    // found is the optimum whatever the order.
    let mut stack = [(0.0f64, 0usize); 64];
    let mut heap = Vec::new();
    let keyed: &mut [(f64, usize)] = if rows.len() <= stack.len() {
        &mut stack[..rows.len()]
    } else {
        heap.resize(rows.len(), (0.0, 0));
        &mut heap
    };
    for (k, (v, o)) in keyed.iter_mut().enumerate() {
        let r = &rows[k];
        *v = (r.b - r.g.dot(u_des)) / r.g.norm().max(1e-300);
        *o = k;
    }
    keyed.sort_unstable_by(|x, y| y.0.total_cmp(&x.0));
    let keyed = &*keyed;
    let ord = |a: usize| keyed[a].1;
    let m = rows.len();
    // One active row.
    for &(_, i) in keyed {
        let gi = rows[i].g;
        let gg = gi.norm_squared();
        let viol = rows[i].b - gi.dot(u_des);
        if gg < 1e-18 || viol <= 0.0 {
            continue;
        }
        let u = u_des + gi * (viol / gg);
        if feasible(&u, rows) {
            return Some((u, [i, 0, 0], 1));
        }
    }
    // Two active rows: u = u_des + λᵢgᵢ + λⱼgⱼ, λ ≥ 0.
    for a in 0..m {
        for b in (a + 1)..m {
            let (i, j) = (ord(a), ord(b));
            let (gi, gj) = (rows[i].g, rows[j].g);
            let gram = Matrix2::new(gi.dot(&gi), gi.dot(&gj), gj.dot(&gi), gj.dot(&gj));
            let rhs = Vector2::new(rows[i].b - gi.dot(u_des), rows[j].b - gj.dot(u_des));
            let Some(inv) = gram.try_inverse() else {
                continue;
            };
            let lam = inv * rhs;
            if lam[0] < 0.0
                || lam[1] < 0.0
                || gram.determinant().abs() < 1e-14 * gram.norm_squared()
            {
                continue;
            }
            let u = u_des + gi * lam[0] + gj * lam[1];
            if feasible(&u, rows) {
                return Some((u, [i, j, 0], 2));
            }
        }
    }
    // Three active rows: Gᵀu = b, λ = G⁻¹(u − u_des) ≥ 0.
    for a in 0..m {
        for b in (a + 1)..m {
            for c in (b + 1)..m {
                let (i, j, k) = (ord(a), ord(b), ord(c));
                let gt = Matrix3::from_rows(&[
                    rows[i].g.transpose(),
                    rows[j].g.transpose(),
                    rows[k].g.transpose(),
                ]);
                if gt.determinant().abs() < 1e-14 * gt.norm_squared().powf(1.5) {
                    continue;
                }
                let Some(inv_gt) = gt.try_inverse() else {
                    continue;
                };
                let u = inv_gt * Vector3::new(rows[i].b, rows[j].b, rows[k].b);
                // u − u_des = G λ with G = gtᵀ ⇒ λ = (gtᵀ)⁻¹ (u − u_des).
                let lam = inv_gt.transpose() * (u - u_des);
                if lam.iter().any(|&l| l < -1e-12) {
                    continue;
                }
                if feasible(&u, rows) {
                    return Some((u, [i, j, k], 3));
                }
            }
        }
    }
    None
}

/// How a box-plus-rows problem was solved.
#[derive(Debug, Clone)]
pub enum Solved {
    /// u_des already satisfied every row.
    Pass(Vector3<f64>),
    /// Exact projection with every row held.
    Exact(Vector3<f64>),
    /// Some soft rows relaxed (weighted slack QP).
    Slack(Vector3<f64>),
    /// No solution: the caller must fly a backup.
    Failed(QpError),
}

/// The thrust or torque box ±`u_max` per axis as six rows.
pub fn box_rows(u_max: f64, out: &mut Vec<HalfSpace>) {
    for k in 0..3 {
        let mut e = Vector3::zeros();
        e[k] = 1.0;
        out.push(HalfSpace {
            g: -e,
            b: -u_max,
            slack_weight: None,
        });
        out.push(HalfSpace {
            g: e,
            b: -u_max,
            slack_weight: None,
        });
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    #[error("the QP is infeasible even with every soft constraint relaxed ({0:?})")]
    Infeasible(String),
    #[error("the QP solver failed: {0}")]
    Solver(String),
}

/// Cached clarabel workspaces (one per problem shape).
const CACHE_SIZE: usize = 16;

/// One clarabel workspace for one problem shape (row count and soft rows).
struct Cached {
    rows: usize,
    soft: Vec<usize>,
    solver: DefaultSolver<f64>,
    last_used: u64,
}

/// The filter's QP solver with its reusable state: clarabel workspaces
/// cached by problem shape (so a repeated shape costs no setup, no
/// allocation and no symbolic factorisation — only value updates and the
/// interior-point iterations) and the exact active-set solver's buffers.
#[derive(Default)]
pub struct Qp {
    cache: Vec<Cached>,
    clock: u64,
    /// clarabel solves so far (the active set did not conclude).
    pub clarabel_solves: u64,
    active: ActiveSet,
    hard: Vec<HalfSpace>,
    soft: Vec<usize>,
    pv: Vec<f64>,
    q: Vec<f64>,
    av: Vec<f64>,
    b: Vec<f64>,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp")
            .field("cached_shapes", &self.cache.len())
            .finish()
    }
}

impl Qp {
    /// The filter's solve: pass-through, else exact projection with every
    /// row held, else the weighted slack QP, else fail (the caller flies a
    /// backup). `slack` receives, per row, how far the answer falls short
    /// of it (0 for rows that hold; only soft rows can fall short).
    ///
    /// The slack QP is solved exactly by a dual active-set method
    /// ([`ActiveSet`]); clarabel takes over if that does not conclude.
    pub fn solve(
        &mut self,
        u_des: &Vector3<f64>,
        rows: &[HalfSpace],
        slack: &mut Vec<f64>,
    ) -> Solved {
        slack.clear();
        slack.resize(rows.len(), 0.0);
        match project(u_des, rows) {
            Some((u, _, 0)) => return Solved::Pass(u),
            Some((u, _, _)) => return Solved::Exact(u),
            None => {}
        }
        // The enumeration covers active sets of ≤ 3 rows; a degenerate
        // optimum (4+ rows through one point) needs the active-set method
        // with every row held before anything is relaxed.
        self.hard.clear();
        self.hard.extend(rows.iter().map(|r| HalfSpace {
            slack_weight: None,
            ..*r
        }));
        if let Ok(u) = self.active.solve(u_des, &self.hard) {
            if feasible(&u, rows) {
                return Solved::Exact(u);
            }
        }
        let u = match self.active.solve(u_des, rows) {
            Ok(u) => match self.polish(u, rows) {
                Some(u) => Ok(u),
                None => self.slack_qp(u_des, rows),
            },
            // The infeasibility certificate is trusted only if the exact
            // projection cannot find a point on the hard rows either.
            Err(ActiveSetError::Infeasible) => {
                self.hard.clear();
                self.hard
                    .extend(rows.iter().filter(|r| r.slack_weight.is_none()).copied());
                if project(u_des, &self.hard).is_some() {
                    self.slack_qp(u_des, rows)
                } else {
                    Err(QpError::Infeasible(
                        "hard rows have no common point".to_string(),
                    ))
                }
            }
            Err(ActiveSetError::NoProgress) => self.slack_qp(u_des, rows),
        };
        match u {
            Ok(u) => {
                for (s, r) in slack.iter_mut().zip(rows) {
                    if r.slack_weight.is_some() {
                        *s = (r.b - r.g.dot(&u)).max(0.0);
                    }
                }
                Solved::Slack(u)
            }
            Err(e) => Solved::Failed(e),
        }
    }

    /// With heavy slack weights the active-set system is ill-conditioned and
    /// the answer can miss a hard row by ~1e-9; move it onto the hard rows
    /// (exact 3-D projection, a step of that size) so hard rows hold to
    /// rounding.
    /// `None` if no point on the hard rows is found near it (the active set
    /// went wrong; clarabel takes over).
    fn polish(&mut self, u: Vector3<f64>, rows: &[HalfSpace]) -> Option<Vector3<f64>> {
        self.hard.clear();
        self.hard
            .extend(rows.iter().filter(|r| r.slack_weight.is_none()).copied());
        match project(&u, &self.hard) {
            Some((v, _, _)) if (v - u).norm() <= 1e-6 * (1.0 + u.norm()) => Some(v),
            _ => None,
        }
    }

    /// min ‖u − u_des‖² + Σ wᵢδᵢ² s.t. gᵢ·u + δᵢ ≥ bᵢ, δᵢ ≥ 0 (δᵢ ≡ 0 for
    /// hard rows), solved by clarabel; returns u (the optimal slack of a
    /// soft row is max(0, bᵢ − gᵢ·u)).
    // Slack-relaxed ASIF (reference §6), with the slack weight p (not √p, a defect of the reference).
    pub fn slack_qp(
        &mut self,
        u_des: &Vector3<f64>,
        rows: &[HalfSpace],
    ) -> Result<Vector3<f64>, QpError> {
        let m = rows.len();
        self.soft.clear();
        self.soft.extend(
            rows.iter()
                .enumerate()
                .filter(|(_, r)| r.slack_weight.is_some())
                .map(|(i, _)| i),
        );
        let k = self.soft.len();
        let nv = 3 + k;
        // P (diagonal): 2 on u, 2w on each slack.
        self.pv.clear();
        self.pv.extend([2.0; 3]);
        self.pv.extend(
            self.soft
                .iter()
                .map(|&r| 2.0 * rows[r].slack_weight.unwrap_or(1.0)),
        );
        self.q.clear();
        self.q.extend(u_des.iter().map(|x| -2.0 * x));
        self.q.resize(nv, 0.0);
        // A x ≤ b in the nonnegative cone: −gᵢ·u − δᵢ ≤ −bᵢ, and −δ ≤ 0.
        // Dense u columns (explicit zeros kept) so the pattern depends only
        // on the shape; each slack column holds its row and its δ ≥ 0 row.
        self.av.clear();
        for c in 0..3 {
            self.av.extend(rows.iter().map(|r| -r.g[c]));
        }
        self.av.extend(std::iter::repeat_n(-1.0, 2 * k));
        self.b.clear();
        self.b.extend(rows.iter().map(|r| -r.b));
        self.b.resize(m + k, 0.0);

        self.clock += 1;
        let hit = self
            .cache
            .iter()
            .position(|c| c.rows == m && c.soft == self.soft);
        let idx = match hit {
            Some(i) => {
                let s = &mut self.cache[i].solver;
                s.update_P(&self.pv)
                    .and_then(|_| s.update_q(&self.q))
                    .and_then(|_| s.update_A(&self.av))
                    .and_then(|_| s.update_b(&self.b))
                    .map_err(|e| QpError::Solver(e.to_string()))?;
                i
            }
            None => {
                let p = CscMatrix::new(
                    nv,
                    nv,
                    (0..=nv).collect(),
                    (0..nv).collect(),
                    self.pv.clone(),
                );
                let mut colptr = Vec::with_capacity(nv + 1);
                let mut rowval = Vec::with_capacity(self.av.len());
                for c in 0..3 {
                    colptr.push(c * m);
                    rowval.extend(0..m);
                }
                for (s, &r) in self.soft.iter().enumerate() {
                    colptr.push(3 * m + 2 * s);
                    rowval.push(r);
                    rowval.push(m + s);
                }
                colptr.push(self.av.len());
                let a = CscMatrix::new(m + k, nv, colptr, rowval, self.av.clone());
                let cones = [SupportedConeT::NonnegativeConeT(m + k)];
                let settings = DefaultSettings::<f64> {
                    verbose: false,
                    max_iter: 100,
                    presolve_enable: false,
                    input_sparse_dropzeros: false,
                    ..DefaultSettings::default()
                };
                let solver = DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, settings)
                    .map_err(|e| QpError::Solver(e.to_string()))?;
                let entry = Cached {
                    rows: m,
                    soft: self.soft.clone(),
                    solver,
                    last_used: 0,
                };
                if self.cache.len() < CACHE_SIZE {
                    self.cache.push(entry);
                    self.cache.len() - 1
                } else {
                    let oldest = (0..self.cache.len())
                        .min_by_key(|&i| self.cache[i].last_used)
                        .unwrap_or(0);
                    self.cache[oldest] = entry;
                    oldest
                }
            }
        };
        self.clarabel_solves += 1;
        let c = &mut self.cache[idx];
        c.last_used = self.clock;
        c.solver.solve();
        let sol = &c.solver.solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let u = Vector3::new(sol.x[0], sol.x[1], sol.x[2]);
                if u.iter().all(|x| x.is_finite()) {
                    Ok(u)
                } else {
                    Err(QpError::Solver("non-finite solution".to_string()))
                }
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Err(QpError::Infeasible(format!("{:?}", sol.status)))
            }
            other => Err(QpError::Solver(format!("{other:?}"))),
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn boxed(u_max: f64) -> Vec<HalfSpace> {
        (0..3)
            .flat_map(|k| {
                let mut e = Vector3::zeros();
                e[k] = 1.0;
                [
                    HalfSpace {
                        g: -e,
                        b: -u_max,
                        slack_weight: None,
                    },
                    HalfSpace {
                        g: e,
                        b: -u_max,
                        slack_weight: None,
                    },
                ]
            })
            .collect()
    }

    #[test]
    fn projection_onto_a_box_clamps() {
        let (u, _, _) = project(&Vector3::new(3.0, -0.5, -2.0), &boxed(1.0)).unwrap();
        assert!((u - Vector3::new(1.0, -0.5, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn infeasible_rows_are_reported() {
        let mut rows = boxed(1.0);
        rows.push(HalfSpace {
            g: Vector3::x(),
            b: 2.0,
            slack_weight: None,
        });
        assert!(project(&Vector3::zeros(), &rows).is_none());
        let mut qp = Qp::default();
        assert!(matches!(
            qp.slack_qp(&Vector3::zeros(), &rows),
            Err(QpError::Infeasible(_))
        ));
        let mut slack = Vec::new();
        assert!(matches!(
            qp.solve(&Vector3::zeros(), &rows, &mut slack),
            Solved::Failed(QpError::Infeasible(_))
        ));
        // With slack on the offending row the QP is solvable and the slack is used.
        rows.last_mut().unwrap().slack_weight = Some(100.0);
        let u = qp.slack_qp(&Vector3::zeros(), &rows).unwrap();
        assert!((u[0] - 1.0).abs() < 1e-6, "{u}");
        let Solved::Slack(u) = qp.solve(&Vector3::zeros(), &rows, &mut slack) else {
            panic!("expected a relaxed solution");
        };
        assert!(
            (u[0] - 1.0).abs() < 1e-6 && (slack[6] - 1.0).abs() < 1e-6,
            "{u} {slack:?}"
        );
    }

    /// Two soft rows that cannot both hold: the relaxation splits as the
    /// closed-form optimum says.
    #[test]
    fn slack_splits_by_weight() {
        let mut qp = Qp::default();
        let mut slack = Vec::new();
        for (w_hi, w_lo) in [(1e9, 1e8), (2.0, 1.0), (1e3, 1e-3)] {
            let mut rows = boxed(1.0);
            // u_x ≥ 0.5 (heavy) and u_x ≤ 0.2 (light).
            rows.push(HalfSpace {
                g: Vector3::x(),
                b: 0.5,
                slack_weight: Some(w_hi),
            });
            rows.push(HalfSpace {
                g: -Vector3::x(),
                b: -0.2,
                slack_weight: Some(w_lo),
            });
            let Solved::Slack(u) = qp.solve(&Vector3::new(0.0, 0.3, 0.0), &rows, &mut slack) else {
                panic!("expected a relaxed solution");
            };
            // Stationarity in u_x: 2u_x − 2w_hi(0.5 − u_x) + 2w_lo(u_x − 0.2) = 0.
            let ux = (w_hi * 0.5 + w_lo * 0.2) / (1.0 + w_hi + w_lo);
            assert!(
                (u - Vector3::new(ux, 0.3, 0.0)).norm() < 1e-7,
                "{u} vs {ux}"
            );
            // Stationarity: u_x + w_lo·δ_lo = w_hi·δ_hi.
            assert!(
                (ux + w_lo * slack[7] - w_hi * slack[6]).abs() < 1e-6 * (1.0 + w_hi * slack[6]),
                "{slack:?}"
            );
        }
    }

    /// A cached workspace solved with new values gives the same answer as a
    /// fresh one.
    #[test]
    fn cached_workspace_matches_a_fresh_one() {
        let mut warm = Qp::default();
        for i in 0..20 {
            let t = i as f64 * 0.3;
            let mut rows = boxed(1.0);
            rows.push(HalfSpace {
                g: Vector3::new(t.cos(), t.sin(), 0.2),
                b: 0.4,
                slack_weight: Some(10.0),
            });
            rows.push(HalfSpace {
                g: Vector3::new(-t.cos(), -t.sin(), 0.1),
                b: 0.3,
                slack_weight: Some(1.0),
            });
            let u_des = Vector3::new(t.sin(), 0.5, -0.2);
            let a = warm.slack_qp(&u_des, &rows).unwrap();
            let b = Qp::default().slack_qp(&u_des, &rows).unwrap();
            assert!((a - b).norm() < 1e-7, "{a} vs {b}");
        }
        assert_eq!(warm.cache.len(), 1);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]
        /// The exact active-set solution of the slack QP agrees with
        /// clarabel on random problems with hard and soft rows, feasible or
        /// not, and both agree on infeasibility.
        #[test]
        fn active_set_matches_clarabel(
            u in prop::array::uniform3(-3.0f64..3.0),
            extra in prop::collection::vec(
                (prop::array::uniform3(-1.0f64..1.0), -1.0f64..1.5, prop::option::of(0i32..9)),
                1..12,
            ),
        ) {
            let mut rows = boxed(1.0);
            for (g, b, w) in extra {
                let g = Vector3::from(g);
                if g.norm() > 0.1 {
                    rows.push(HalfSpace { g, b, slack_weight: w.map(|e| 10f64.powi(e)) });
                }
            }
            let u = Vector3::from(u);
            let mut qp = Qp::default();
            let active = qp
                .active
                .solve(&u, &rows)
                .and_then(|a| qp.polish(a, &rows).ok_or(ActiveSetError::NoProgress));
            let clarabel = qp.slack_qp(&u, &rows);
            match (active, clarabel) {
                (Ok(a), Ok(c)) => {
                    // The active set reaches the optimum: its objective is no
                    // worse than the interior point's (to 1e-5 relative;
                    // weights up to 1e8 here, where clarabel's own answer is
                    // only accurate to ~1e-4). (With
                    // large weights clarabel's u is only as accurate as its
                    // relative tolerance allows, so u is compared only for
                    // moderate weights.)
                    let f = |x: &Vector3<f64>| {
                        (x - u).norm_squared()
                            + rows
                                .iter()
                                .filter_map(|r| r.slack_weight.map(|w| w * (r.b - r.g.dot(x)).max(0.0).powi(2)))
                                .sum::<f64>()
                    };
                    // (clarabel may miss heavy-weighted hard rows by ~1e-5 and
                    // so undercut the exact optimum: compared only when its
                    // answer holds them.)
                    let hard: Vec<HalfSpace> = rows.iter().filter(|r| r.slack_weight.is_none()).copied().collect();
                    if feasible(&c, &hard) {
                        prop_assert!(f(&a) <= f(&c) * (1.0 + 1e-5) + 1e-9, "objective {} vs clarabel {}", f(&a), f(&c));
                    }

                    let w_max = rows.iter().filter_map(|r| r.slack_weight).fold(0.0, f64::max);
                    if w_max <= 100.0 {
                        prop_assert!((a - c).norm() < 1e-4, "active set {a} vs clarabel {c}");
                    }
                    prop_assert!(feasible(&a, &rows.iter().filter(|r| r.slack_weight.is_none()).copied().collect::<Vec<_>>()));
                }
                (Err(ActiveSetError::Infeasible), Err(QpError::Infeasible(_))) => {}
                (Err(ActiveSetError::NoProgress), _) => {}
                // clarabel did not conclude (nearly degenerate problems): the
                // active set's answer must still hold the hard rows.
                (Err(ActiveSetError::Infeasible), Err(QpError::Solver(_))) => {}
                // A nearly infeasible problem that clarabel "almost" solves
                // by missing a hard row.
                (Err(ActiveSetError::Infeasible), Ok(c)) => {
                    let hard: Vec<HalfSpace> = rows.iter().filter(|r| r.slack_weight.is_none()).copied().collect();
                    prop_assert!(!feasible(&c, &hard), "clarabel found a feasible point {c}");
                }
                (Ok(a), Err(QpError::Solver(_))) => {
                    prop_assert!(feasible(&a, &rows.iter().filter(|r| r.slack_weight.is_none()).copied().collect::<Vec<_>>()));
                }
                (a, c) => prop_assert!(false, "active set {a:?} vs clarabel {c:?}"),
            }
        }

        /// The exact projection agrees with clarabel on random feasible problems.
        #[test]
        fn exact_projection_matches_clarabel(
            u in prop::array::uniform3(-3.0f64..3.0),
            extra in prop::collection::vec((prop::array::uniform3(-1.0f64..1.0), -0.8f64..0.0), 0..8),
        ) {
            let mut rows = boxed(1.0);
            for (g, b) in extra {
                let g = Vector3::from(g);
                if g.norm() > 0.1 {
                    // b ≤ 0 keeps the origin feasible.
                    rows.push(HalfSpace { g, b: b * g.norm() * 0.25, slack_weight: None });
                }
            }
            let u = Vector3::from(u);
            let (exact, _, _) = project(&u, &rows).expect("feasible by construction");
            let c = Qp::default().slack_qp(&u, &rows).expect("clarabel solves it");
            prop_assert!((exact - c).norm() < 1e-4, "exact {exact} vs clarabel {c}");
        }
    }
}
