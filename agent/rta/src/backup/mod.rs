//! Verified backup controllers of the switching RTA.
//!
//! * [`braking`]: cancel the velocity relative to the chief (and the CWH
//!   drift acceleration), per-axis saturated. Used when the ASIF has no
//!   solution: it removes every closing speed.
//! * [`park`]: drive the velocity to a closed natural-motion trajectory
//!   through the current position whose closest approach to the chief is
//!   at least a clearance ([`parking_velocity`] picks it), after which the
//!   deputy coasts on that ellipse at no cost: the passively safe parking
//!   orbit the fuel limit latches onto. Within a deadband it coasts.
//!   [`park_among`] checks the whole 3-D coast over one orbit against the
//!   chief and the neighbours' coasting motion; a motion that passes as
//!   it is, drift included, is not corrected (no chasing of noise); when
//!   no orbit through the current point clears the chief and
//!   the neighbours, it takes the one that comes least short of the
//!   clearances.

use crate::attitude::PointingLaw;
use crate::barrier::AttitudeBackup;
use crate::state::{Model, RtaState};
use nalgebra::Vector3;

mod coast;
pub use coast::{coast_clearance_m, Coasting, DriftTable, PeerDrift, FINE_DRIFT_SAMPLES};

/// Torque of an attitude backup: the same pointing law the deputy flies,
/// aimed at ±sun (which turns at −n about ẑ).
pub fn attitude_backup_torque(b: AttitudeBackup, s: &RtaState, m: &Model) -> Vector3<f64> {
    let pd = PointingLaw {
        inertia_kgm2: m.inertia_kgm2,
        wheel_inertia_kgm2: 1.0,
        torque_max_nm: m.torque_max_nm,
        rate_max_radps: m.limits.body_rate_max_radps,
        pointing_gain_per_s: 0.1,
        rate_gain_per_s: 0.5,
        w_hill_radps: Vector3::new(0.0, 0.0, m.n),
    };
    let sun_rate = Vector3::new(0.0, 0.0, -m.n);
    let (axis, target) = match b {
        AttitudeBackup::AxisAwayFromSun(a) => (a, -s.sun_hill),
        AttitudeBackup::AxisToSun(a) => (a, s.sun_hill),
    };
    pd.point(
        &s.q_body_to_hill,
        &s.w_body_radps,
        &s.h_wheel_nms,
        &axis,
        &target,
        &sun_rate,
    )
}

/// Rate damping: the attitude fallback when the torque QP has no solution.
pub fn rate_damping(s: &RtaState, m: &Model) -> Vector3<f64> {
    let (w_rel, _) = crate::attitude::relative_rate(s, m);
    saturate(-m.inertia_kgm2.component_mul(&w_rel) * 0.5, m.torque_max_nm)
}

fn saturate(u: Vector3<f64>, u_max: f64) -> Vector3<f64> {
    u.map(|x| {
        if x.is_finite() {
            x.clamp(-u_max, u_max)
        } else {
            0.0
        }
    })
}

/// Thrust that brings the relative velocity to zero as fast as allowed.
pub fn braking(s: &RtaState, m: &Model) -> Vector3<f64> {
    let a_free = m.free_accel(&s.r_hill_m, &s.v_hill_mps);
    m.clamp_thrust(&(-(s.v_hill_mps / m.dt_s + a_free) * m.mass_kg))
}

/// Closest approach to the origin of the in-plane natural-motion ellipse
/// x = a·sin θ, y = y_c + 2a·cos θ (semi-axes a radial, 2a along-track,
/// centre (0, y_c)).
// d² = a² + 3a²c² + 4a·y_c·c + y_c², c = cos θ ∈ [−1, 1]: minimum at c* = −2y_c/(3a)
// when |c*| ≤ 1 (d² = a² − y_c²/3), else at c = ∓1 (d = |2a − |y_c||) (bounded CWH solution, Clohessy & Wiltshire 1960).
pub fn ellipse_clearance(a: f64, y_c: f64) -> f64 {
    if a <= 0.0 {
        return y_c.abs();
    }
    let c = -2.0 * y_c / (3.0 * a);
    if c.abs() <= 1.0 {
        (a * a - y_c * y_c / 3.0).max(0.0).sqrt()
    } else {
        (2.0 * a - y_c.abs()).abs()
    }
}

/// Clearance of the closed trajectory through in-plane (x0, y0) whose
/// along-track offset from its centre there is `s` = y0 − y_c.
fn clearance_of(x0: f64, y0: f64, s: f64) -> f64 {
    // x0 = a·sin θ, y0 − y_c = 2a·cos θ ⇒ a² = x0² + s²/4.
    ellipse_clearance((x0 * x0 + s * s / 4.0).sqrt(), y0 - s)
}

/// Velocity that puts the deputy at `r` on a closed natural-motion
/// trajectory (no along-track drift) whose closest approach to the chief
/// is at least `clearance_m`, changing the velocity as little as
/// possible; out of plane it keeps its (bounded) motion.
///
/// Every closed in-plane trajectory through (x0, y0) has ẏ = −2n·x0 and
/// ẋ = n·s/2 for some centre offset s = y0 − y_c; the one through the
/// current point centred on the chief (the classical choice, s = y0)
/// passes only √(x0² + y0²/4) from it — 7.75 m from a point 15.5 m
/// along-track. This searches s for the feasible orbit nearest the
/// current ẋ. Every orbit through `r` passes through `r`, so when the
/// deputy is itself inside the clearance (in plane) the target is 90 % of
/// its in-plane distance instead, and if no orbit clears at all, the one
/// that comes closest. The clearance is kept in plane, which bounds the
/// 3-D distance from below.
// Bounded CWH solution x = a·sin(nt+φ), y = y_c + 2a·cos(nt+φ) (Clohessy & Wiltshire 1960; reference §8).
pub fn parking_velocity(
    r: &Vector3<f64>,
    v: &Vector3<f64>,
    n: f64,
    clearance_m: f64,
) -> Vector3<f64> {
    parking_velocity_with(r, v, n, clearance_m, |_, _| true)
}

/// A deputy already on an orbit that keeps the clearances stays on it; a
/// new orbit is chosen to keep this much more (m), so that the deadband's
/// small velocity errors (2 mm/s in ẋ moves the centre offset by ≈ 4 m)
/// do not send a parked deputy back to re-plan every tick.
pub const PARK_HEADROOM_M: f64 = 5.0;

/// [`parking_velocity`] with a further condition on the centre offset s,
/// given extra clearance in metres to keep (e.g. [`PeerDrift::clears`]); if
/// no orbit meets it, the chief's clearance alone decides.
pub fn parking_velocity_with(
    r: &Vector3<f64>,
    v: &Vector3<f64>,
    n: f64,
    clearance_m: f64,
    also: impl Fn(f64, f64) -> bool,
) -> Vector3<f64> {
    let v_both = search(r, v, n, clearance_m, &also);
    match v_both {
        Some(v_t) => v_t,
        None => search(r, v, n, clearance_m, &|_, _| true)
            .unwrap_or_else(|| Vector3::new(n * r[1] / 2.0, -2.0 * n * r[0], v[2])),
    }
}

fn search(
    r: &Vector3<f64>,
    v: &Vector3<f64>,
    n: f64,
    clearance_m: f64,
    also: &dyn Fn(f64, f64) -> bool,
) -> Option<Vector3<f64>> {
    let (x0, y0) = (r[0], r[1]);
    let rho = x0.hypot(y0);
    let clearance_m = if rho > clearance_m {
        clearance_m
    } else {
        0.9 * rho
    };
    let at = |s: f64| Vector3::new(n * s / 2.0, -2.0 * n * x0, v[2]);
    // Keep the current ẋ if that orbit clears.
    let s0 = 2.0 * v[0] / n;
    if !s0.is_finite() {
        return Some(at(y0));
    }
    if clearance_of(x0, y0, s0) >= clearance_m && also(s0, 0.0) {
        return Some(at(s0));
    }
    // A new orbit keeps the headroom too (unless the deputy is itself too
    // close for it: then what the point allows).
    let clearance_m = if rho > clearance_m + PARK_HEADROOM_M {
        clearance_m + PARK_HEADROOM_M
    } else {
        clearance_m
    };
    let chief_ok = |s: f64| clearance_of(x0, y0, s) >= clearance_m;
    let ok = |s: f64| chief_ok(s) && also(s, PARK_HEADROOM_M);
    // Feasible offsets form intervals a few clearances wide: sample a grid
    // wide enough to hold every orbit up to 4× the deputy's distance (and
    // s0 itself), take the feasible sample nearest s0, then bisect toward s0
    // to the boundary.
    const SAMPLES: usize = 512;
    let span = 4.0 * (rho + clearance_m) + s0.abs();
    let grid = |k: usize| -span + 2.0 * span * k as f64 / (SAMPLES - 1) as f64;
    // Samples that clear the chief, nearest s0 first (walking outward from
    // s0, equal distances lower sample first); of the 32 nearest, the first
    // that also meets `also` wins (farther orbits cost more than they are
    // worth checking every tick). If none clears, the sample that comes
    // closest (a full scan, in that rare case only).
    // The first sample that qualifies on one side of s0 need not lie on
    // the side whose boundary is nearer (the grid is not centred on s0), so
    // the walk goes on one grid step past it for the other side's first.
    let step = 2.0 * span / (SAMPLES - 1) as f64;
    let mut found: [Option<f64>; 2] = [None, None];
    let mut any_feasible = false;
    let mut checked = 0;
    for s in outward(SAMPLES, s0, grid) {
        if let Some(b) = found[0].or(found[1]) {
            if (s - s0).abs() > (b - s0).abs() + step {
                break;
            }
        }
        let side = usize::from(s > s0);
        if found[side].is_some() {
            continue;
        }
        if clearance_of(x0, y0, s) >= clearance_m {
            any_feasible = true;
            if also(s, PARK_HEADROOM_M) {
                found[side] = Some(s);
                continue;
            }
            checked += 1;
            if checked == 32 && found == [None, None] {
                break;
            }
        }
    }
    let mut widest = (f64::NEG_INFINITY, y0);
    if !any_feasible {
        for k in 0..SAMPLES {
            let s = grid(k);
            let c = clearance_of(x0, y0, s);
            if c > widest.0 {
                widest = (c, s);
            }
        }
    }
    // Bisect toward s0 to the boundary (b meets both conditions, s0 not);
    // of the two sides, the boundary nearer s0.
    let best = found
        .into_iter()
        .flatten()
        .map(|b| {
            let (mut lo, mut hi) = (s0, b);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if ok(mid) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            hi
        })
        .min_by(|a, b| (a - s0).abs().total_cmp(&(b - s0).abs()));
    match best {
        Some(b) => Some(at(b)),
        // Nothing clears the chief: the orbit that comes closest to it.
        None if !any_feasible && widest.0.is_finite() => Some(at(widest.1)),
        // Orbits clear the chief but none the neighbours: the caller decides.
        None => None,
    }
}

/// The grid samples `grid(0..len)` (increasing) in order of distance from
/// `s0`, equal distances the lower sample first.
fn outward(len: usize, s0: f64, grid: impl Fn(usize) -> f64) -> impl Iterator<Item = f64> {
    // First sample above s0 (the grid increases).
    let split = (0..len).find(|&k| grid(k) > s0).unwrap_or(len);
    let (mut lo, mut hi) = (split, split);
    std::iter::from_fn(move || {
        let below = (lo > 0).then(|| grid(lo - 1));
        let above = (hi < len).then(|| grid(hi));
        match (below, above) {
            (Some(b), Some(a)) if (b - s0).abs() <= (a - s0).abs() => {
                lo -= 1;
                Some(b)
            }
            (_, Some(a)) => {
                hi += 1;
                Some(a)
            }
            (Some(b), None) => {
                lo -= 1;
                Some(b)
            }
            (None, None) => None,
        }
    })
}

/// A parked deputy keeps its current orbit unless another comes this much
/// (m) less short of the clearances (halo design: no chatter between near-equal orbits).
pub const WIDEST_HYSTERESIS_M: f64 = 1.0;

/// The closed natural-motion orbit through the current point that comes
/// least short of the clearances (chief `clearance_m`, neighbours'
/// coasting motion `peer_clear_m`) over one orbit, in 3-D: max over the
/// centre offset s and ż of min(chief margin, neighbour margin), among the
/// orbits `fuel_left_mps` (‖·‖₁) pays for and the thrusters left can make.
/// When the deputy is itself inside the chief's clearance no orbit through
/// it can clear; this one keeps the
/// most (out of plane, the cross-track motion is phased against the radial
/// one: the e/i-vector separation of D'Amico & Montenbruck 2006, found by
/// search rather than by formula). The deputy's motion as it is stays if it
/// comes within [`WIDEST_HYSTERESIS_M`] of the best. If the fuel pays for no
/// closed orbit at all, the best is chosen regardless and the rest of the
/// fuel is spent toward it.
fn widest_orbit(
    s: &RtaState,
    m: &Model,
    table: &DriftTable,
    clearance_m: f64,
    peers: &[Coasting],
    peer_clear_m: f64,
    fuel_left_mps: f64,
) -> Vector3<f64> {
    let chief = [(Vector3::zeros(), Vector3::zeros())];
    let (r, n) = (&s.r_hill_m, m.n);
    let vy_closed = -2.0 * n * r[0];
    // The closed orbits with cross-track rate ż, predicted against the
    // chief and the neighbours (then linear-time in the centre offset s).
    let drift = |vz: f64| {
        let v = Vector3::new(0.0, vy_closed, vz);
        (
            PeerDrift::new(table, r, &v, &chief, clearance_m),
            PeerDrift::new(table, r, &v, peers, peer_clear_m),
        )
    };
    let of = |(c, p): &(PeerDrift, PeerDrift), sc: f64| (c.margin(sc), p.margin(sc));
    // (chief margin, neighbour margin) of the closed orbit (ż, s).
    let margins = |vz: f64, sc: f64| of(&drift(vz), sc);
    let at = |vz: f64, sc: f64| Vector3::new(n * sc / 2.0, vy_closed, vz);
    let cost = |vz: f64, sc: f64| (at(vz, sc) - s.v_hill_mps).abs().sum();
    // Every closed orbit through the point costs at least the change in ẏ
    // (and |Δẋ| + |Δż| more): if even that is too dear, none is affordable,
    // and the rest of the fuel is spent toward the best regardless.
    let fuel_left_mps = if (vy_closed - s.v_hill_mps[1]).abs() > fuel_left_mps {
        f64::INFINITY
    } else {
        fuel_left_mps
    };
    // (Affordable: paid for, and made by the thrusters left.)
    let affordable = |vz: f64, sc: f64| {
        cost(vz, sc) <= fuel_left_mps && m.failed_thrust.reaches(&(at(vz, sc) - s.v_hill_mps))
    };
    let s0 = 2.0 * s.v_hill_mps[0] / n;
    let vz0 = s.v_hill_mps[2];
    if !s0.is_finite() || !vz0.is_finite() {
        return at(0.0, r[1]);
    }
    // The motion as it is (its own ẏ, drift and all).
    let g_cur = {
        let c = PeerDrift::new(table, r, &s.v_hill_mps, &chief, clearance_m);
        let p = PeerDrift::new(table, r, &s.v_hill_mps, peers, peer_clear_m);
        (c.margin(s0), p.margin(s0))
    };
    // Grid: ż up to 4n·|r| either way (cross-track amplitudes up to about
    // four times the distance), centre offsets up to 4× the distance plus
    // the clearance either way; and the orbits on which the current point
    // is the closest approach to the chief (r·v = 0: n·x·s/2 − 2n·x·y + z·ż
    // = 0, a line in (s, ż)), the best there can be for the chief.
    let rho = r.norm();
    let (vz_span, s_span) = (4.0 * n * rho, 4.0 * (rho + clearance_m) + s0.abs());
    // (9 ż values, odd so ż = 0 is one; 25 offsets; 33 on the line.)
    const VZ: usize = 9;
    const SS: usize = 25;
    const LINE: usize = 33;
    // (Only the orbits the fuel pays for are scored.)
    let mut grid = Vec::with_capacity(VZ * SS + LINE + 1);
    grid.push((vz0, s0, margins(vz0, s0)));
    let offset = |k: usize| -s_span + 2.0 * s_span * k as f64 / (SS - 1) as f64;
    for i in 0..VZ {
        let vz = -vz_span + 2.0 * vz_span * i as f64 / (VZ - 1) as f64;
        if !(0..SS).any(|k| affordable(vz, offset(k))) {
            continue;
        }
        // One prediction per ż, evaluated at every centre offset.
        let (c, p) = drift(vz);
        for sc in (0..SS).map(offset).filter(|&sc| affordable(vz, sc)) {
            grid.push((vz, sc, (c.coarse_margin(sc), p.coarse_margin(sc))));
        }
    }
    // The line, in velocity terms x·ẋ + z·ż = 2n·x·y: its point nearest
    // the origin of (ẋ, ż) and its direction, sampled ±4n·|r| along it.
    let (x, y, z) = (r[0], r[1], r[2]);
    let w2 = x * x + z * z;
    if w2 > 1e-6 * rho * rho {
        let base = 2.0 * n * x * y / w2;
        let w = w2.sqrt();
        for k in 0..LINE {
            let t = -vz_span + 2.0 * vz_span * k as f64 / (LINE - 1) as f64;
            let (vx, vz) = (base * x - t * z / w, base * z + t * x / w);
            let sc = 2.0 * vx / n;
            if affordable(vz, sc) {
                grid.push((vz, sc, margins(vz, sc)));
            }
        }
    }
    // The chief first: only orbits within the hysteresis of the best chief
    // margin (or clearing the chief, if some do) compete on the worse of
    // the two margins; so a neighbour whose own coast is unsafe whatever
    // this deputy does cannot leave it on an orbit into the chief.
    // (Ranked on the coarse margins; the pick and the current orbit are then
    // re-scored on every sample, which fixes the floor.) Orbits the fuel
    // left does not pay for do not compete.
    let pick = |floor: f64, g: (f64, f64)| {
        if g.0 >= floor {
            g.0.min(g.1)
        } else {
            g.0 - 1e6
        }
    };
    let c_coarse = grid
        .iter()
        .filter(|g| affordable(g.0, g.1))
        .map(|g| g.2 .0)
        .fold(g_cur.0, f64::max);
    let coarse_floor = c_coarse.min(0.0) - WIDEST_HYSTERESIS_M;
    let (_, vz_b, s_b) = grid
        .iter()
        .filter(|g| affordable(g.0, g.1))
        .map(|&(vz, sc, g)| (pick(coarse_floor, g), vz, sc))
        .fold(
            (f64::NEG_INFINITY, vz0, s0),
            |a, x| if x.0 > a.0 { x } else { a },
        );
    let mut best_drift = drift(vz_b);
    let g_b = of(&best_drift, s_b);
    let floor = g_cur.0.max(g_b.0).min(0.0) - WIDEST_HYSTERESIS_M;
    let current = pick(floor, g_cur);
    let mut best = (
        if affordable(vz_b, s_b) {
            pick(floor, g_b)
        } else {
            f64::NEG_INFINITY
        },
        vz_b,
        s_b,
    );
    // Pattern search from the best sample (a move in s keeps the best's
    // prediction; one in ż makes a new one).
    let (mut dz, mut ds) = (vz_span / (VZ - 1) as f64, s_span / (SS - 1) as f64);
    for _ in 0..24 {
        let (g0, vz, sc) = best;
        let mut step = (f64::NEG_INFINITY, vz, sc);
        let mut step_drift = None;
        for (a, b) in [(dz, 0.0), (-dz, 0.0), (0.0, ds), (0.0, -ds)] {
            let (vz1, s1) = (vz + a, sc + b);
            if !affordable(vz1, s1) {
                continue;
            }
            let (g, d) = if a == 0.0 {
                (of(&best_drift, s1), None)
            } else {
                let d = drift(vz1);
                (of(&d, s1), Some(d))
            };
            let objective = pick(floor, g);
            if objective > step.0 {
                step = (objective, vz1, s1);
                step_drift = d;
            }
        }
        if step.0 > g0 {
            best = step;
            if let Some(d) = step_drift {
                best_drift = d;
            }
        } else {
            dz /= 2.0;
            ds /= 2.0;
        }
    }
    if current >= best.0 - WIDEST_HYSTERESIS_M {
        s.v_hill_mps
    } else {
        at(best.1, best.2)
    }
}

/// Thrust toward the parking orbit ([`parking_velocity`]) for one step;
/// zero when the velocity is within `deadband_mps` (‖·‖₁) of it.
pub fn park(s: &RtaState, m: &Model, clearance_m: f64, deadband_mps: f64) -> Vector3<f64> {
    park_among(s, m, clearance_m, deadband_mps, None, f64::INFINITY)
}

/// Neighbours and what parking keeps from them, for [`park_among`].
#[derive(Debug, Clone, Copy)]
pub struct ParkAmong<'a> {
    pub table: &'a DriftTable,
    /// Clearance kept from each neighbour's coasting motion, m.
    pub peer_clear_m: f64,
}

/// [`park`], checked on the whole 3-D coasting motion over one orbit
/// (`among.table`): clear of the chief by
/// `clearance_m` and of every sensed neighbour's coasting motion by
/// `peer_clear_m`. The motion as it is (its drift included) coasts if it
/// keeps those; else out of plane it keeps ż if that clears, else stops
/// it. An orbit clear of the neighbours is taken only if `fuel_left_mps`
/// (‖·‖₁) pays for entering it: a manoeuvre broken off for want of fuel
/// leaves the deputy on an orbit nothing verified, so with too little fuel
/// the chief comes first (and a deputy already coasting clear of it stays
/// put).
pub fn park_among(
    s: &RtaState,
    m: &Model,
    clearance_m: f64,
    deadband_mps: f64,
    among: Option<ParkAmong>,
    fuel_left_mps: f64,
) -> Vector3<f64> {
    parking_target(s, m, clearance_m, among, fuel_left_mps)
        .and_then(|v_t| correction(s, m, &v_t, deadband_mps))
        .unwrap_or_else(Vector3::zeros)
}

/// The thrust that makes up the difference to the velocity `v_t` in one
/// step (within the thrust box); `None` when it is within `deadband_mps`
/// (‖·‖₁).
pub fn correction(
    s: &RtaState,
    m: &Model,
    v_t: &Vector3<f64>,
    deadband_mps: f64,
) -> Option<Vector3<f64>> {
    let dv = v_t - s.v_hill_mps;
    (dv.abs().sum() > deadband_mps).then(|| m.clamp_thrust(&(dv * (m.mass_kg / m.dt_s))))
}

/// The velocity [`park_among`] steers to; `None` when the motion as it is
/// passes the coast check (coast on).
pub fn parking_target(
    s: &RtaState,
    m: &Model,
    clearance_m: f64,
    among: Option<ParkAmong>,
    fuel_left_mps: f64,
) -> Option<Vector3<f64>> {
    // Paid for, and made by the thrusters left: an orbit that needs a
    // failed side would be steered to and never reached, leaving the deputy
    // on one nothing verified.
    let affordable = |v_t: &Vector3<f64>| {
        let dv = v_t - s.v_hill_mps;
        dv.abs().sum() <= fuel_left_mps && m.failed_thrust.reaches(&dv)
    };
    let v_t = match among {
        Some(ParkAmong {
            table,
            peer_clear_m,
        }) => {
            let ps: Vec<Coasting> = s.peers.iter().map(|p| (p.r_hill_m, p.v_hill_mps)).collect();
            // The in-plane clearance bounds the 3-D distance only away from
            // the orbit normal: check the whole 3-D coasting motion against
            // the chief too (sampled over one orbit, like the neighbours).
            let chief = [(Vector3::zeros(), Vector3::zeros())];
            let r = &s.r_hill_m;
            let s_now = 2.0 * s.v_hill_mps[0] / m.n;
            // The motion as it is, drift and all, keeps the clearances as
            // predicted from the estimate: coast (noise within them is not
            // chased).
            let c = PeerDrift::new(table, r, &s.v_hill_mps, &chief, clearance_m);
            let p = PeerDrift::new(table, r, &s.v_hill_mps, &ps, peer_clear_m);
            if s_now.is_finite() && c.clears(s_now, 0.0) && p.clears(s_now, 0.0) {
                return None;
            }
            // An orbit clear of the chief and the neighbours, nearest the
            // current one; out of plane, keep ż if that clears, else stop
            // it. Failing that, the nearest clear of the chief alone.
            let mut both = None;
            let mut chief_only = None;
            for vz in [s.v_hill_mps[2], 0.0] {
                // Closed orbits (ẏ = −2n·x); ẋ is the search's.
                let v = Vector3::new(s.v_hill_mps[0], -2.0 * m.n * r[0], vz);
                let c = PeerDrift::new(table, r, &v, &chief, clearance_m);
                let p = PeerDrift::new(table, r, &v, &ps, peer_clear_m);
                // (ẋ = n·x/2 on the orbit with centre offset x.)
                let reach_x = |x: f64| {
                    let dv = Vector3::new(m.n * x / 2.0 - s.v_hill_mps[0], 0.0, 0.0);
                    m.failed_thrust.reaches(&dv)
                };
                let v_t = parking_velocity_with(r, &v, m.n, clearance_m, |x, extra| {
                    reach_x(x) && c.clears(x, extra) && p.clears(x, extra)
                });
                let x = 2.0 * v_t[0] / m.n;
                if c.clears(x, 0.0) && affordable(&v_t) {
                    if p.clears(x, 0.0) {
                        both = Some(v_t);
                        break;
                    }
                    chief_only.get_or_insert(v_t);
                }
            }
            // None (latched inside the chief's clearance, or short of
            // fuel): the orbit whose worst shortfall over the next orbit is
            // least, in 3-D, the chief first, among those the fuel pays for.
            both.or(chief_only).unwrap_or_else(|| {
                widest_orbit(s, m, table, clearance_m, &ps, peer_clear_m, fuel_left_mps)
            })
        }
        None => parking_velocity(&s.r_hill_m, &s.v_hill_mps, m.n, clearance_m),
    };
    Some(v_t)
}

/// Δv (‖·‖₁, m/s) needed to enter the parking orbit from `s`.
pub fn parking_cost(s: &RtaState, m: &Model, clearance_m: f64) -> f64 {
    (parking_velocity(&s.r_hill_m, &s.v_hill_mps, m.n, clearance_m) - s.v_hill_mps)
        .abs()
        .sum()
}

#[cfg(test)]
mod tests;
