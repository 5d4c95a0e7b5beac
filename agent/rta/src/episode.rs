//! Closed-loop episodes of deputies under the RTA with a chosen primary
//! controller: translational ones on the exact CWH model, attitude ones on
//! the true rigid-body dynamics with reaction wheels. The harness of the
//! safety property tests and of `halo bench rta`.

use crate::barrier::Hardness;
use crate::state::{Model, Peer, RtaState};
use crate::{Decision, Rta, RtaError, SolverPath};
use halo_physics::attitude::{RigidBody, WheelLimits, Wheels};
use halo_physics::constants::WHEEL_ACCEL_MAX_RADPS2;
use halo_physics::cwh::{CwhStep, State6};
use halo_physics::sun::sun_hill;
use nalgebra::{UnitQuaternion, Vector3};

/// Collision distance, chief–deputy and deputy–deputy, m.
const COLLISION_M: f64 = 10.0;

/// Deliberately unsafe primary controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primary {
    /// Full thrust toward the chief.
    TowardChief,
    /// Full thrust toward the nearest other deputy (the chief if alone).
    TowardNeighbor,
    /// Full thrust away from the chief.
    Outward,
    /// Random full-thrust bang-bang on each axis, switching every 20 s.
    BangBang,
}

#[derive(Debug, Clone)]
pub struct Episode {
    pub set: String,
    pub initial: Vec<State6>,
    pub primary: Primary,
    pub ticks: u64,
    pub seed: u64,
    pub sun_theta0_rad: f64,
    pub model: Model,
    pub fuel_budget_mps: f64,
}

#[derive(Debug, Clone, Default)]
pub struct EpisodeResult {
    pub steps: u64,
    pub min_chief_m: f64,
    pub min_pair_m: f64,
    /// Ticks at which a hard constraint's own h (unbiased) was negative.
    pub hard_violations: u64,
    /// Largest Δv any deputy spent, m/s (the fuel limit keeps it within the budget).
    pub max_delta_v_mps: f64,
    /// Decisions that relaxed a soft constraint while nothing of higher
    /// priority was binding (must be empty).
    pub unforced_relaxations: Vec<String>,
    pub timing: StepTimes,
}

/// How the filter steps of an episode went: times and solver paths.
#[derive(Debug, Clone, Default)]
pub struct StepTimes {
    /// Filter step times, µs (when recorded).
    pub times_us: Vec<f64>,
    /// Decisions per solver path: pass, exact, slack, backup.
    pub paths: [u64; 4],
    /// Slowest step per solver path, µs.
    pub max_us_by_path: [f64; 4],
    /// Slack QPs that needed clarabel (the exact active set did not conclude).
    pub clarabel_solves: u64,
    /// Decisions in which the sampled-data guard moved the command.
    pub guarded: u64,
}

impl StepTimes {
    /// Count one decision (and keep its time if `record_time`).
    fn record(&mut self, d: &Decision, record_time: bool) {
        if record_time {
            self.times_us.push(d.solve_time_us);
        }
        let k = match d.path {
            None | Some(SolverPath::Pass) => 0,
            Some(SolverPath::Exact) => 1,
            Some(SolverPath::Slack) => 2,
            Some(SolverPath::Backup) => 3,
        };
        self.paths[k] += 1;
        self.max_us_by_path[k] = self.max_us_by_path[k].max(d.solve_time_us);
        self.guarded += u64::from(d.guard_blend.is_some());
    }
}

/// xorshift64*: a tiny deterministic generator for the bang-bang primary.
fn next(state: &mut u64) -> u64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    state.wrapping_mul(0x2545_F491_4F6C_DD1D)
}

/// Is every deputy of `xs` inside the safe set of `rta`'s constraints (no
/// barrier negative), each seeing the others as peers and the sun along
/// `sun_hill`? The safe starts of the proof-of-safety tests and of the
/// benchmark are drawn until this holds.
pub fn inside_safe_set(rta: &mut Rta, xs: &[State6], sun_hill: Vector3<f64>) -> bool {
    xs.iter().enumerate().all(|(i, x)| {
        let s = RtaState::of_state6(x, sun_hill).with_peers(peers_of(xs, i));
        !rta.evaluate(&s).iter().any(|(_, h, _)| *h < 0.0)
    })
}

/// The bang-bang primary's next command: ±`u_max` on each axis, signs from `rng`.
pub fn bang_bang(rng: &mut u64, u_max: f64) -> Vector3<f64> {
    Vector3::from_fn(|_, _| if next(rng) & 1 == 0 { u_max } else { -u_max })
}

fn full(dir: Vector3<f64>, u_max: f64) -> Vector3<f64> {
    let m = dir.amax();
    if m > 0.0 {
        dir * (u_max / m)
    } else {
        Vector3::zeros()
    }
}

/// Every deputy but `i`, as cooperating peers with ids 1, 2, … by position.
pub fn peers_of(xs: &[State6], i: usize) -> Vec<Peer> {
    peers_among(xs, i, &[])
}

/// [`peers_of`], with the peers whose fuel limit has latched (`latched[j]`)
/// non-cooperative, as flight software counts them: a deputy parking on
/// what fuel it has left does not brake for its neighbours.
pub fn peers_among(xs: &[State6], i: usize, latched: &[bool]) -> Vec<Peer> {
    xs.iter()
        .enumerate()
        .filter(|(j, _)| *j != i)
        .map(|(j, x)| Peer {
            id: j as u32 + 1,
            r_hill_m: x.fixed_rows::<3>(0).into_owned(),
            v_hill_mps: x.fixed_rows::<3>(3).into_owned(),
            cooperative: !latched.get(j).copied().unwrap_or(false),
            sigma_r_m: 0.0,
            sigma_v_mps: 0.0,
        })
        .collect()
}

pub fn run_episode(e: &Episode, record_times: bool) -> Result<EpisodeResult, RtaError> {
    let m = e.model;
    let step = CwhStep::new(m.n, m.dt_s, m.mass_kg);
    let mut xs = e.initial.clone();
    let mut rtas: Vec<Rta> = (0..xs.len())
        .map(|_| Rta::new(&e.set, m, e.fuel_budget_mps))
        .collect::<Result<_, _>>()?;
    let mut dv = vec![0.0; xs.len()];
    let mut rng = e.seed | 1;
    let mut bang = vec![Vector3::zeros(); xs.len()];
    let mut out = EpisodeResult {
        min_chief_m: f64::INFINITY,
        min_pair_m: f64::INFINITY,
        ..Default::default()
    };
    if record_times {
        out.timing.times_us.reserve((e.ticks as usize) * xs.len());
    }
    let mut us = vec![Vector3::zeros(); xs.len()];
    let names: Vec<&'static str> = rtas
        .first()
        .map(|r| r.constraint_names())
        .unwrap_or_default();
    let hard_names: Vec<&'static str> = rtas
        .first()
        .map(|r| {
            r.help()
                .iter()
                .filter(|(_, h, _, _)| *h == Hardness::Hard)
                .map(|(n, _, _, _)| *n)
                .collect()
        })
        .unwrap_or_default();
    for tick in 0..e.ticks {
        let sun = sun_hill(e.sun_theta0_rad, m.n, tick as f64 * m.dt_s);
        let latched: Vec<bool> = rtas.iter().map(Rta::fuel_latched).collect();
        if tick % 20 == 0 {
            for b in bang.iter_mut() {
                *b = bang_bang(&mut rng, m.u_max_n);
            }
        }
        for i in 0..xs.len() {
            let p = xs[i].fixed_rows::<3>(0).into_owned();
            let v = xs[i].fixed_rows::<3>(3).into_owned();
            let peers = peers_among(&xs, i, &latched);
            let u_des = match e.primary {
                Primary::TowardChief => full(-p, m.u_max_n),
                Primary::Outward => full(p, m.u_max_n),
                Primary::BangBang => bang[i],
                Primary::TowardNeighbor => {
                    let aim = peers
                        .iter()
                        .map(|q| q.r_hill_m - p)
                        .min_by(|a, b| a.norm().total_cmp(&b.norm()))
                        .unwrap_or(-p);
                    full(aim, m.u_max_n)
                }
            };
            let s = RtaState::at(p, v, sun)
                .with_peers(peers)
                .with_delta_v_used(dv[i])
                .with_thermal_power(290.0, 1.0, 1.0);
            let rta = &mut rtas[i];
            let d = rta.filter(&s, &u_des);
            out.timing.record(d, record_times);
            // Priority rule: a soft constraint may be relaxed only if something
            // ranked above it was binding in the same decision.
            let rank = |row: &str| {
                names
                    .iter()
                    .position(|n| row.starts_with(n))
                    .unwrap_or(usize::MAX)
            };
            // (A backup decision means the hard constraints themselves could not
            // all hold: every relaxation in it is forced.)
            let relaxed = if d.path == Some(SolverPath::Backup) {
                &d.binding[..0]
            } else {
                &d.binding[..]
            };
            for b in relaxed.iter().filter(|b| b.slack > 1e-6) {
                let r = rank(&b.name);
                // Forced: something ranked above it (or the thrust limit, or a
                // hard constraint) was binding — or it is the weighted QP's
                // coupling to a lower-ranked relaxation: the weights differ by
                // 10× per rank, so a higher-ranked row may take a sliver
                // (≤ 1 % here) of the slack its lower-ranked partner takes.
                let forced = d.binding.iter().any(|o| {
                    o.name != b.name
                        && (o.name == "thrust_limit"
                            || rank(&o.name) < r
                            || hard_names.iter().any(|h| o.name.starts_with(h))
                            || (rank(&o.name) > r && o.slack >= 100.0 * b.slack))
                });
                if !forced {
                    out.unforced_relaxations.push(format!(
                        "t={tick} {} (binding {:?}, path {:?})",
                        b.name, d.binding, d.path
                    ));
                }
            }
            us[i] = nalgebra::Vector3::from(d.u_act);
        }
        for i in 0..xs.len() {
            xs[i] = step.step(&xs[i], &us[i]);
            dv[i] += us[i].abs().sum() / m.mass_kg * m.dt_s;
            out.max_delta_v_mps = out.max_delta_v_mps.max(dv[i]);
            let dc = xs[i].fixed_rows::<3>(0).norm();
            out.min_chief_m = out.min_chief_m.min(dc);
            if dc < COLLISION_M {
                out.hard_violations += 1;
            }
            for j in 0..i {
                let dp = (xs[i].fixed_rows::<3>(0) - xs[j].fixed_rows::<3>(0)).norm();
                out.min_pair_m = out.min_pair_m.min(dp);
                if dp < COLLISION_M {
                    out.hard_violations += 1;
                }
            }
        }
        out.steps += 1;
    }
    out.timing.clarabel_solves = rtas.iter().map(|r| r.clarabel_solves()).sum();
    Ok(out)
}

/// Unsafe attitude primaries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttitudePrimary {
    /// Slew the camera boresight (body x) into the sun at full torque.
    SlewIntoSun,
    /// Full torque on every axis (spin up).
    SpinUp,
}

#[derive(Debug, Clone)]
pub struct AttitudeEpisode {
    pub set: String,
    pub q_body_to_hill0: UnitQuaternion<f64>,
    /// Body rate relative to Hill's frame at t = 0, rad/s.
    pub w_rel0_radps: Vector3<f64>,
    pub sun_theta0_rad: f64,
    pub primary: AttitudePrimary,
    pub ticks: u64,
    pub model: Model,
}

#[derive(Debug, Clone, Default)]
pub struct AttitudeResult {
    pub steps: u64,
    /// Closest approach of the boresight to the sun, degrees.
    pub min_sun_angle_deg: f64,
    /// Largest body rate relative to Hill's frame (any axis), rad/s.
    pub max_rate_radps: f64,
    /// Torque-filter steps.
    pub timing: StepTimes,
}

/// One deputy's attitude under the torque filter: the true rigid body with
/// reaction wheels (4 sub-steps per 1 s control step), camera boresight
/// along body x, a deputy parked at 100 m on the radial axis.
pub fn run_attitude_episode(
    e: &AttitudeEpisode,
    record_times: bool,
) -> Result<AttitudeResult, RtaError> {
    let m = e.model;
    let n = m.n;
    let lim = WheelLimits {
        torque_max_nm: m.torque_max_nm,
        wheel_inertia_kgm2: m.wheel_inertia_kgm2,
        wheel_speed_max_radps: m.wheel_speed_max_radps,
        wheel_accel_max_radps2: WHEEL_ACCEL_MAX_RADPS2,
    };
    // Inertial frame = Hill at t = 0; Hill rotates at n about z.
    let w0 = e.w_rel0_radps + e.q_body_to_hill0.inverse() * Vector3::new(0.0, 0.0, n);
    let mut body = RigidBody::new(e.q_body_to_hill0, w0, m.inertia_kgm2);
    let mut wheels = Wheels::default();
    let mut rta = Rta::new(&e.set, m, 20.0)?;
    let mut out = AttitudeResult {
        min_sun_angle_deg: f64::INFINITY,
        ..Default::default()
    };
    if record_times {
        out.timing.times_us.reserve(e.ticks as usize);
    }
    for tick in 0..e.ticks {
        let t = tick as f64 * m.dt_s;
        let q =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -n * t) * body.q_body_to_inertial;
        let s = RtaState::at(
            Vector3::new(100.0, 0.0, 0.0),
            Vector3::zeros(),
            sun_hill(e.sun_theta0_rad, n, t),
        )
        .at_time(t)
        .with_attitude(q, body.w_body_radps, wheels.h_wheel_nms)
        .with_thermal_power(290.0, 300_000.0, 360_000.0);
        let b = s.q_body_to_hill * Vector3::x();
        let angle = b.dot(&s.sun_hill).clamp(-1.0, 1.0).acos().to_degrees();
        out.min_sun_angle_deg = out.min_sun_angle_deg.min(angle);
        let (w_rel, _) = crate::attitude::relative_rate(&s, &m);
        out.max_rate_radps = out.max_rate_radps.max(w_rel.amax());
        let tau_des = match e.primary {
            AttitudePrimary::SpinUp => Vector3::repeat(m.torque_max_nm),
            AttitudePrimary::SlewIntoSun => {
                let axis = s.q_body_to_hill.inverse() * b.cross(&s.sun_hill);
                axis.map(|x| m.torque_max_nm * x.signum())
            }
        };
        let d = rta.filter_torque(&s, &tau_des);
        out.timing.record(d, record_times);
        let tau = wheels.achievable(&lim, &Vector3::from(d.u_act));
        for _ in 0..4 {
            body.step(&mut wheels, &tau, m.dt_s / 4.0);
        }
        out.steps += 1;
    }
    out.timing.clarabel_solves = rta.clarabel_solves();
    Ok(out)
}
