//! The slack QP in clarabel: the general formulation and the cross-check of
//! the exact solvers, with workspaces cached per problem shape.

use super::{HalfSpace, Qp, QpError};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::Vector3;

/// Cached clarabel workspaces (one per problem shape).
pub(super) const CACHE_SIZE: usize = 16;

/// One clarabel workspace for one problem shape (row count and soft rows).
pub(super) struct Cached {
    rows: usize,
    soft: Vec<usize>,
    solver: DefaultSolver<f64>,
    last_used: u64,
}

impl Qp {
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
