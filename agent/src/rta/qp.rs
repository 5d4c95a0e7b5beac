//! The filter's quadratic programs, in thrust space (3 variables).
//!
//! * [`project`]: exact solution of min ‖u − u_des‖² s.t. gᵢ·u ≥ bᵢ by
//!   enumerating active sets of size ≤ 3 and accepting the first KKT point
//!   (feasible, multipliers ≥ 0) — for a strictly convex QP that point is
//!   the global optimum. No allocation; microseconds.
//! * [`solve_with_slack`]: the general formulation with one slack per soft
//!   row, min ‖u − u_des‖² + Σ wᵢδᵢ², solved by clarabel. Used when the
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
    let m = rows.len();
    // One active row.
    for i in 0..m {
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
    for i in 0..m {
        for j in (i + 1)..m {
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
    for i in 0..m {
        for j in (i + 1)..m {
            for k in (j + 1)..m {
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
    /// clarabel with slack on the soft rows.
    Slack(SlackSolution),
    /// No solution: the caller must fly a backup.
    Failed(QpError),
}

/// The filter's solve: pass-through, else exact projection with every row
/// held, else the weighted slack QP (clarabel), else fail (the caller flies
/// a backup).
pub fn solve(u_des: &Vector3<f64>, rows: &[HalfSpace]) -> Solved {
    match project(u_des, rows) {
        Some((u, _, 0)) => Solved::Pass(u),
        Some((u, _, _)) => Solved::Exact(u),
        None => match solve_with_slack(u_des, rows) {
            Ok(s) => Solved::Slack(s),
            Err(e) => Solved::Failed(e),
        },
    }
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

/// Result of the slack formulation.
#[derive(Debug, Clone)]
pub struct SlackSolution {
    pub u: Vector3<f64>,
    /// Slack per row (0 for hard rows).
    pub slack: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    #[error("the QP is infeasible even with every soft constraint relaxed ({0:?})")]
    Infeasible(String),
    #[error("the QP solver failed: {0}")]
    Solver(String),
}

/// min ‖u − u_des‖² + Σ wᵢδᵢ² s.t. gᵢ·u + δᵢ ≥ bᵢ, δᵢ ≥ 0 (δᵢ ≡ 0 for hard rows), solved by clarabel.
// Slack-relaxed ASIF (reference §6), with the slack weight p (not √p, a defect of the reference).
pub fn solve_with_slack(
    u_des: &Vector3<f64>,
    rows: &[HalfSpace],
) -> Result<SlackSolution, QpError> {
    let soft: Vec<usize> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.slack_weight.is_some())
        .map(|(i, _)| i)
        .collect();
    let nv = 3 + soft.len();
    // P (upper triangle): 2 on u, 2w on each slack.
    let mut pi = Vec::with_capacity(nv);
    let mut pv = Vec::with_capacity(nv);
    for k in 0..3 {
        pi.push(k);
        pv.push(2.0);
    }
    for (s, &r) in soft.iter().enumerate() {
        pi.push(3 + s);
        pv.push(2.0 * rows[r].slack_weight.unwrap_or(1.0));
    }
    let p = CscMatrix::new_from_triplets(nv, nv, pi.clone(), pi, pv);
    let mut q = vec![0.0; nv];
    for k in 0..3 {
        q[k] = -2.0 * u_des[k];
    }
    // A x ≤ b in the nonnegative cone: −gᵢ·u − δᵢ ≤ −bᵢ, and −δ ≤ 0.
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (row, r) in rows.iter().enumerate() {
        for k in 0..3 {
            if r.g[k] != 0.0 {
                ai.push(row);
                aj.push(k);
                av.push(-r.g[k]);
            }
        }
        if let Some(s) = soft.iter().position(|&x| x == row) {
            ai.push(row);
            aj.push(3 + s);
            av.push(-1.0);
        }
        b.push(-r.b);
    }
    for s in 0..soft.len() {
        ai.push(rows.len() + s);
        aj.push(3 + s);
        av.push(-1.0);
        b.push(0.0);
    }
    let m = rows.len() + soft.len();
    let a = CscMatrix::new_from_triplets(m, nv, ai, aj, av);
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let settings = DefaultSettings::<f64> {
        verbose: false,
        max_iter: 100,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| QpError::Solver(e.to_string()))?;
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let u = Vector3::new(sol.x[0], sol.x[1], sol.x[2]);
            let mut slack = vec![0.0; rows.len()];
            for (s, &r) in soft.iter().enumerate() {
                slack[r] = sol.x[3 + s].max(0.0);
            }
            if u.iter().all(|x| x.is_finite()) {
                Ok(SlackSolution { u, slack })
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
        assert!(matches!(
            solve_with_slack(&Vector3::zeros(), &rows),
            Err(QpError::Infeasible(_))
        ));
        // With slack on the offending row the QP is solvable and the slack is used.
        rows.last_mut().unwrap().slack_weight = Some(100.0);
        let s = solve_with_slack(&Vector3::zeros(), &rows).unwrap();
        assert!(s.u[0] <= 1.0 + 1e-6 && s.slack[6] > 0.9, "{s:?}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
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
            let c = solve_with_slack(&u, &rows).expect("clarabel solves it");
            prop_assert!((exact - c.u).norm() < 1e-4, "exact {exact} vs clarabel {}", c.u);
        }
    }
}
