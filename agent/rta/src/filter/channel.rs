//! What the thrust and the torque channel share: turning barrier rows into
//! the QP's half-spaces (hard rows held, soft rows relaxed by priority),
//! guarding the QP against non-finite rows, and writing the decision
//! record. Each channel differs only in its [`ChannelSpec`].

use super::{write_row_name, Decision, RowReport, Slot, SolverPath};
use super::{SLACK_WEIGHT_RATIO, TOP_SLACK_WEIGHT};
use crate::barrier::{Hardness, Row};
use crate::qp::HalfSpace;
use nalgebra::Vector3;

/// The scale of one actuator channel.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChannelSpec {
    /// ‖u_act − u_des‖ above which the filter counts as intervening, in
    /// the actuator's unit (N or N·m).
    pub intervene_eps: f64,
    /// Tolerance (relative to 1 + |b|) within which a row counts as active
    /// at the answer: 1e-6 of the actuator's scale (1 N of thrust, 1 mN·m
    /// of torque).
    pub active_tol: f64,
}

/// Rows whose coefficients are not finite would poison the QP: replace
/// each with its most conservative reading (the actuator cannot help,
/// nothing more than zero is demanded) and say so.
pub(super) fn sanitize(rows: &mut [Row], slots: &[Slot]) {
    for r in rows.iter_mut() {
        if !(r.lg.iter().all(|x| x.is_finite())
            && r.lf.is_finite()
            && r.alpha.is_finite()
            && r.h.is_finite())
        {
            tracing::warn!(
                constraint = slots[r.constraint].barrier.spec().name,
                "non-finite barrier row; ignored this step"
            );
            r.lg = Vector3::zeros();
            r.lf = 0.0;
            r.alpha = 0.0;
            r.h = if r.h.is_finite() { r.h } else { 0.0 };
            r.phi = if r.phi.is_finite() { r.phi } else { 0.0 };
        }
    }
}

/// One half-space lg·u ≥ −lf − α(h) per row, after the actuator box: hard
/// rows get no slack; soft rows get slack weighted by their constraint's
/// priority rank (rank 1: 1e9, each lower rank 10× less). With `hard_only`
/// (the fuel limit has latched: what is left of the budget is for the
/// parking orbit and the hard constraints) soft rows demand nothing.
pub(super) fn push_rows(
    rows: &[Row],
    slots: &[Slot],
    half: &mut Vec<HalfSpace>,
    hard_only: bool,
    waived: &[bool],
) {
    let mut soft_rank = 0u32;
    let mut last_constraint = usize::MAX;
    for (i, r) in rows.iter().enumerate() {
        let hard = slots[r.constraint].barrier.spec().hardness == Hardness::Hard;
        if !hard && r.constraint != last_constraint {
            soft_rank += 1;
            last_constraint = r.constraint;
        }
        let w = (!hard).then(|| TOP_SLACK_WEIGHT / SLACK_WEIGHT_RATIO.powi(soft_rank as i32 - 1));
        if (hard_only && !hard) || waived.get(i).copied().unwrap_or(false) {
            // Vacuous: 0·u ≥ −1e9, like a monitoring row.
            half.push(HalfSpace {
                g: Vector3::zeros(),
                b: -1e9,
                slack_weight: w,
            });
            continue;
        }
        half.push(HalfSpace {
            g: r.lg,
            b: -r.lf - r.alpha,
            slack_weight: w,
        });
    }
}

/// Start the decision record of a step: commands, deviation, whether the
/// filter intervened, the path and the fallback taken.
pub(super) fn begin(
    d: &mut Decision,
    spec: ChannelSpec,
    u_des: &Vector3<f64>,
    u: &Vector3<f64>,
    path: SolverPath,
    fallback: Option<String>,
    slack: &[f64],
) {
    d.u_des = (*u_des).into();
    d.u_act = (*u).into();
    d.deviation_n = (u - u_des).norm();
    d.intervened = d.deviation_n > spec.intervene_eps || fallback.is_some();
    d.path = Some(path);
    d.fallback = fallback;
    d.slack_used = slack.iter().sum();
    d.binding.clear();
    d.min_h = f64::INFINITY;
    d.min_h_name.clear();
}

/// The rows binding at the answer `u` (active, or violated by `u_des`), on
/// a step that intervened, and the lowest h with its row's name. A row the
/// actuator cannot move (zero coefficients) never binds it.
#[allow(clippy::too_many_arguments)]
pub(super) fn record_rows(
    d: &mut Decision,
    spec: ChannelSpec,
    rows: &[Row],
    half: &[HalfSpace],
    slack: &[f64],
    u: &Vector3<f64>,
    u_des: &Vector3<f64>,
    slots: &[Slot],
) {
    let mut min_row = None;
    for (i, r) in rows.iter().enumerate() {
        let hs = &half[6 + i];
        let tol = spec.active_tol * (1.0 + hs.b.abs());
        let margin_act = hs.g.dot(u) - hs.b + slack[6 + i];
        let violated_by_des = hs.g.dot(u_des) < hs.b - tol;
        if r.h < d.min_h {
            d.min_h = r.h;
            min_row = Some(i);
        }
        let active = margin_act.abs() <= tol.max(spec.active_tol) || violated_by_des;
        if d.intervened && active && hs.g != Vector3::zeros() {
            let mut name = String::new();
            write_row_name(&mut name, slots, r);
            d.binding.push(RowReport {
                name,
                h: r.h,
                slack: slack[6 + i],
            });
        }
    }
    if let Some(i) = min_row {
        write_row_name(&mut d.min_h_name, slots, &rows[i]);
    }
}
