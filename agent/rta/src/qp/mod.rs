//! The filter's quadratic programs, in thrust space (3 variables).
//!
//! * [`project`]: exact solution of min ‖u − u_des‖² s.t. gᵢ·u ≥ bᵢ by
//!   enumerating active sets of size ≤ 3 and accepting the first KKT point
//!   (feasible, multipliers ≥ 0) — for a strictly convex QP that point is
//!   the global optimum. No allocation; microseconds.
//! * [`ActiveSet`] ([`active_set`]): the weighted slack QP solved exactly
//!   by a dual active-set method;
//! * [`Qp::slack_qp`] ([`clarabel_qp`]): the general formulation with one slack per soft
//!   row, min ‖u − u_des‖² + Σ wᵢδᵢ², solved by clarabel with its workspace
//!   cached per problem shape. Used (rank by rank, [`Qp::solve`]) when the
//!   hard-everything problem has no solution, and to cross-check
//!   [`project`] in tests.

mod active_set;
mod clarabel_qp;
#[cfg(test)]
mod tests;

pub use active_set::{ActiveSet, ActiveSetError};
use clarabel_qp::Cached;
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

/// The thrust box lo ≤ u ≤ hi per axis as six rows (u_k ≤ hi_k, then
/// u_k ≥ lo_k, for k = x, y, z).
pub fn box_rows(lo: &Vector3<f64>, hi: &Vector3<f64>, out: &mut Vec<HalfSpace>) {
    for k in 0..3 {
        let mut e = Vector3::zeros();
        e[k] = 1.0;
        out.push(HalfSpace {
            g: -e,
            b: -hi[k],
            slack_weight: None,
        });
        out.push(HalfSpace {
            g: e,
            b: lo[k],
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
}
