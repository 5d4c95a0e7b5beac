//! Hierarchical waypoint guidance over preset viewpoints: a high-level
//! planner picks the next viewpoint (and hop time), a low-level flyer
//! flies there.
//!
//! * planner `Greedy` (the classical baseline, below) or `Learned` (a
//!   DQN-trained Q-network scoring the same candidates, see
//!   [`crate::policy::planner`]);
//! * flyer `Cw` (closed-loop CW two-impulse targeting, the baseline) or
//!   `Nncs` (the PPO-trained neural-network controller, see
//!   [`crate::policy::nncs`]).
//!
//! Viewpoints are the 20 vertices of a dodecahedron around the chief. On
//! arrival at one, the baseline picks the next greedily: the most inspection
//! points not yet known seen that will be visible and lit from it at
//! arrival, less a Δv penalty, among viewpoints within a hop angle, not
//! claimed by a peer (fleet channel), closer to this deputy than to any
//! sensed neighbour (plant sensors: works without radio), whose free-drift
//! transfer stays clear of the chief, of every neighbour's coasting path
//! (and announced transfer, where its intent is heard) and of the sun
//! keep-out cone as it turns (both planners fall back to hops that cross
//! the cone only when none is clear of it). It then flies a
//! CW two-impulse transfer of fixed duration, re-targeting every tick
//! (closed loop), with the arrival burn merged into the next departure.

use crate::knowledge::Knowledge;
use crate::observation::{Neighbor, Observation};
use crate::policy::actions::greedy_action;
use crate::policy::mlp::{Mlp, MlpF32, Workspace, Workspace32};
use crate::policy::nncs::{in_sun_cone, nncs_obs, nncs_thrust, NNCS_HEADS};
pub use crate::policy::planner::Candidate;
use crate::policy::planner::{candidate_features, PlannerDecision, PLANNER_FEAT_LEN};
use halo_physics::cwh::{free_drift, state6, transfer_velocity, State6};
use halo_physics::inspection::{Camera, Points};
use halo_proto::DeputyId;
use halo_world::scenario::Scenario;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The 20 vertices of a regular dodecahedron on a sphere of `radius_m`.
// Dodecahedron vertices (±1,±1,±1), (0,±1/φ,±φ), (±1/φ,±φ,0), (±φ,0,±1/φ); Coxeter, Regular Polytopes.
pub fn dodecahedron(radius_m: f64) -> Vec<Vector3<f64>> {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let ip = 1.0 / phi;
    let mut v = Vec::with_capacity(20);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                v.push(Vector3::new(sx, sy, sz));
            }
        }
    }
    for a in [-1.0, 1.0] {
        for b in [-1.0, 1.0] {
            v.push(Vector3::new(0.0, a * ip, b * phi));
            v.push(Vector3::new(a * ip, b * phi, 0.0));
            v.push(Vector3::new(a * phi, 0.0, b * ip));
        }
    }
    v.into_iter().map(|p| p.normalize() * radius_m).collect()
}

/// Weight of Δv against newly seen points in the greedy score (points per m/s).
const DV_PENALTY_POINTS_PER_MPS: f64 = 2.0;
/// Unlit-but-visible points count this much (they may be lit later).
const UNLIT_WEIGHT: f64 = 0.1;

/// How a candidate hop is kept out of the sun keep-out cone (with the
/// planner's margin, [`in_sun_cone`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SunCheck {
    /// Not at all (the baseline's fallback when every hop crosses the cone).
    Off,
    /// The viewpoint, at arrival (the learned planner's candidate set).
    Arrival,
    /// The whole free-drift transfer, the cone turning with the sun (the
    /// baseline: a hop through the cone is bent by the RTA's sun keep-out
    /// every tick and re-solved every tick).
    Path,
}

/// A sensed neighbour's coasting state, and its announced transfer
/// (initial state, time to go) where heard ([`Guidance::neighbor_paths`]).
#[derive(Debug, Clone, Copy)]
struct NeighborPaths {
    coast: State6,
    announced: Option<(State6, f64)>,
}

#[derive(Debug, Clone)]
pub struct Target {
    /// The viewpoint flown to; `None` while holding where it is, before
    /// any viewpoint was this deputy's (it then claims none).
    pub viewpoint: Option<u16>,
    pub r_hill_m: Vector3<f64>,
    pub arrival_t_s: f64,
}

/// The high-level planner.
#[derive(Debug, Clone)]
pub enum Planner {
    /// Greedy information gain less a Δv penalty (the classical baseline).
    Greedy,
    /// argmax of a Q-network over the candidates' features; `epsilon`-greedy
    /// exploration and a decision log while training.
    Learned(Box<LearnedPlanner>),
}

#[derive(Debug, Clone)]
pub struct LearnedPlanner {
    pub q: Arc<Mlp>,
    /// Hop durations it chooses among, s (the policy set's).
    pub hop_times_s: Vec<f64>,
    ws: Workspace,
    pub epsilon: f64,
    rng: ChaCha8Rng,
    /// Every decision taken (filled only when `record` is set).
    pub record: bool,
    pub log: Vec<PlannerDecision>,
}

impl LearnedPlanner {
    pub fn new(q: Arc<Mlp>, hop_times_s: Vec<f64>, epsilon: f64, seed: u64, record: bool) -> Self {
        Self {
            q,
            hop_times_s,
            ws: Workspace::default(),
            epsilon,
            rng: ChaCha8Rng::seed_from_u64(seed),
            record,
            log: Vec::new(),
        }
    }
}

/// The low-level flyer.
#[derive(Debug, Clone)]
pub enum Flyer {
    /// Closed-loop CW two-impulse targeting (the classical baseline).
    Cw,
    /// The neural-network control system (argmax per thrust axis), in f32
    /// (`guidance.nncs_precision = "f32"`, the default).
    Nncs { net: Arc<MlpF32>, ws: Workspace32 },
    /// The same in f64: the trained network exactly.
    NncsF64 { net: Arc<Mlp>, ws: Workspace },
}

#[derive(Debug, Clone)]
pub struct Guidance {
    pub planner: Planner,
    pub flyer: Flyer,
    n: f64,
    mass_kg: f64,
    thrust_max_n: f64,
    hop_time_s: f64,
    max_hop_cos: f64,
    min_pass_m: f64,
    deadband_mps: f64,
    keep_clear_m: f64,
    max_time_s: f64,
    viewpoints: Vec<Vector3<f64>>,
    /// The chief's inspection points (body axes) the gain is predicted over.
    points: Points,
    camera: Camera,
    pub target: Option<Target>,
}

impl Guidance {
    /// The classical baseline: greedy planner, CW flyer.
    pub fn baseline(sc: &Scenario) -> Self {
        Self::new(sc, Planner::Greedy, Flyer::Cw)
    }

    pub fn new(sc: &Scenario, planner: Planner, flyer: Flyer) -> Self {
        let g = &sc.guidance;
        Self {
            planner,
            flyer,
            n: sc.dynamics.mean_motion_radps,
            mass_kg: sc.deputy.mass_kg,
            thrust_max_n: sc.deputy.thrust_max_n,
            hop_time_s: g.hop_time_s,
            max_hop_cos: g.max_hop_angle_deg.to_radians().cos(),
            min_pass_m: g.min_pass_distance_m.max(sc.safety.chief_collision_m),
            deadband_mps: g.deadband_mps,
            keep_clear_m: 2.0 * sc.safety.deputy_collision_m,
            max_time_s: sc.mission.max_time_s,
            viewpoints: dodecahedron(g.viewpoint_radius_m),
            points: Points::new(sc.inspection.points, sc.inspection.sphere_radius_m),
            camera: Camera {
                // The guidance assumes the camera is on the chief; from a
                // viewpoint the whole chief fits in the field of view.
                half_fov_rad: std::f64::consts::PI,
                sphere_radius_m: sc.inspection.sphere_radius_m,
            },
            target: None,
        }
    }

    /// Chief attitude and sun `dt` seconds ahead: constant chief body rate,
    /// Hill frame turning at n about ẑ (so inertially fixed things turn −n).
    fn predict(&self, obs: &Observation, dt: f64) -> (UnitQuaternion<f64>, Vector3<f64>) {
        let frame = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -self.n * dt);
        let q = frame
            * obs.q_chief_to_hill
            * UnitQuaternion::from_scaled_axis(obs.w_chief_body_radps * dt);
        (q, frame * obs.sun_hill)
    }

    /// Points not yet known seen that will be in view from viewpoint `vp` at
    /// `t + dt`: (lit, unlit).
    fn gain(&self, know: &Knowledge, obs: &Observation, vp: &Vector3<f64>, dt: f64) -> (f64, f64) {
        let (q, sun) = self.predict(obs, dt);
        let r = q.to_rotation_matrix();
        let at_chief = -vp.normalize();
        let mut lit = 0.0;
        let mut unlit = 0.0;
        for (i, p_body) in self.points.body().iter().enumerate() {
            if know.is_seen(i) {
                continue;
            }
            let p = r * p_body;
            if self.camera.sees(&p, vp, &at_chief, &sun) {
                lit += 1.0;
            } else if p.dot(vp) >= self.camera.sphere_radius_m * self.camera.sphere_radius_m {
                unlit += 1.0;
            }
        }
        (lit, unlit)
    }

    /// Does the free-drift transfer from the deputy's position with
    /// velocity `v` stay clear of the chief for `t` s (and, with
    /// [`SunCheck::Path`], out of the sun cone as it turns)?
    fn clear_path(&self, obs: &Observation, v: &Vector3<f64>, t: f64, sun: SunCheck) -> bool {
        let x0 = state6(&obs.r_hill_m, v);
        (1..=30).all(|k| {
            let tk = t * k as f64 / 30.0;
            let r = free_drift(self.n, &x0, tk).fixed_rows::<3>(0).into_owned();
            r.norm() >= self.min_pass_m
                && !(sun == SunCheck::Path && in_sun_cone(&r, &self.predict(obs, tk).1))
        })
    }

    /// Do two free-drift paths from `a` and `b` stay `keep_clear_m` apart
    /// over `horizon_s` (30 samples)?
    fn paths_clear(&self, a: &State6, b: &State6, horizon_s: f64) -> bool {
        (1..=30).all(|k| {
            let t = horizon_s * k as f64 / 30.0;
            (free_drift(self.n, a, t) - free_drift(self.n, b, t))
                .fixed_rows::<3>(0)
                .norm()
                >= self.keep_clear_m
        })
    }

    /// A sensed neighbour's announced transfer (its intent on the fleet
    /// channel), flown from its sensed state now: the initial state of the
    /// free-drift transfer and its time to go. `None` when no intent is
    /// heard, it is about to arrive, or it cannot be solved.
    fn announced_transfer(
        &self,
        obs: &Observation,
        know: &Knowledge,
        nb: &Neighbor,
    ) -> Option<(State6, f64)> {
        let p = know.peer(nb.id)?;
        let t_go = p.intent.arrival_t_s - obs.t_s;
        if t_go < 5.0 * obs.dt_s {
            return None;
        }
        let r_target = Vector3::from(p.intent.r_target_hill_m);
        let v = transfer_velocity(self.n, &nb.r_hill_m, &r_target, t_go)?;
        Some((state6(&nb.r_hill_m, &v), t_go))
    }

    /// Each sensed neighbour's predicted paths: its coasting state (plant
    /// sensors: what it does between its own burns, and all that is known
    /// without radio) and, where its intent is heard, its announced
    /// transfer with the time to go. Computed once per planning, not per
    /// candidate.
    fn neighbor_paths(&self, obs: &Observation, know: &Knowledge) -> Vec<NeighborPaths> {
        obs.neighbors
            .iter()
            .map(|nb| NeighborPaths {
                coast: state6(&nb.r_hill_m, &nb.v_hill_mps),
                announced: self.announced_transfer(obs, know, nb),
            })
            .collect()
    }

    /// Does the transfer stay `keep_clear_m` from every neighbour's
    /// coasting path and, where heard, from its announced transfer up to
    /// its arrival?
    fn clear_of_neighbors(
        &self,
        obs: &Observation,
        paths: &[NeighborPaths],
        v_req: &Vector3<f64>,
        hop_s: f64,
    ) -> bool {
        let me = state6(&obs.r_hill_m, v_req);
        paths.iter().all(|p| {
            self.paths_clear(&me, &p.coast, hop_s)
                && p.announced
                    .is_none_or(|(x, t_go)| self.paths_clear(&me, &x, hop_s.min(t_go)))
        })
    }

    /// Does the transfer still to fly pass within `keep_clear_m` of the
    /// announced transfer of a sensed neighbour with a lower id? Two
    /// deputies planning on the same tick each check the other's old
    /// path; once both hear the new intents, the higher id re-plans (both
    /// see the same two intents, so exactly one yields).
    fn crosses_announced(&self, obs: &Observation, know: &Knowledge, me: DeputyId) -> bool {
        let Some(t) = self.target.as_ref().filter(|t| t.viewpoint.is_some()) else {
            return false;
        };
        let t_go = t.arrival_t_s - obs.t_s;
        if t_go < 5.0 * obs.dt_s {
            return false;
        }
        // Every tick: solve the own transfer only if a lower id announced one.
        let theirs: Vec<(State6, f64)> = obs
            .neighbors
            .iter()
            .filter(|nb| nb.id < me)
            .filter_map(|nb| self.announced_transfer(obs, know, nb))
            .collect();
        if theirs.is_empty() {
            return false;
        }
        let Some(v) = transfer_velocity(self.n, &obs.r_hill_m, &t.r_hill_m, t_go) else {
            return false;
        };
        let mine = state6(&obs.r_hill_m, &v);
        theirs
            .iter()
            .any(|(x, t_nb)| !self.paths_clear(&mine, x, t_go.min(*t_nb)))
    }

    /// Feasible next hops for each of `hop_times`: not the current
    /// viewpoint, within the hop angle (any angle if none is), not claimed
    /// by a peer (fleet channel), closer to this deputy than to any sensed
    /// neighbour (plant sensors: works without radio), with a free-drift
    /// transfer clear of the chief and of every neighbour's coasting path;
    /// out of the sun keep-out cone on arrival or all the way, as `sun` says.
    pub fn candidates(
        &self,
        obs: &Observation,
        know: &Knowledge,
        me: DeputyId,
        hop_times: &[f64],
        sun: SunCheck,
    ) -> Vec<Candidate> {
        let r = obs.r_hill_m;
        let dir = r.normalize();
        let current = self.target.as_ref().and_then(|t| t.viewpoint);
        let paths = self.neighbor_paths(obs, know);
        let mut out = Vec::new();
        for widen in [false, true] {
            for (i, vp) in self.viewpoints.iter().enumerate() {
                let i16 = i as u16;
                if Some(i16) == current {
                    continue;
                }
                if !widen && vp.normalize().dot(&dir) < self.max_hop_cos {
                    continue;
                }
                let claimed = know
                    .peers()
                    .any(|(_, p)| p.intent.viewpoint == i16 && p.intent.arrival_t_s > obs.t_s);
                if claimed {
                    continue;
                }
                // Plant-sensor deconfliction (no radio needed): a viewpoint
                // belongs to the deputy currently closest to it.
                let mine = obs.neighbors.iter().all(|nb| {
                    let (d_me, d_nb) = ((r - vp).norm(), (nb.r_hill_m - vp).norm());
                    d_me < d_nb || (d_me == d_nb && me < nb.id)
                });
                if !mine {
                    continue;
                }
                for &hop_s in hop_times {
                    if sun == SunCheck::Arrival && in_sun_cone(vp, &self.predict(obs, hop_s).1) {
                        continue;
                    }
                    let Some(v_req) = transfer_velocity(self.n, &r, vp, hop_s) else {
                        continue;
                    };
                    if !self.clear_path(obs, &v_req, hop_s, sun)
                        || !self.clear_of_neighbors(obs, &paths, &v_req, hop_s)
                    {
                        continue;
                    }
                    let (lit, unlit) = self.gain(know, obs, vp, hop_s);
                    out.push(Candidate {
                        viewpoint: i16,
                        r_hill_m: *vp,
                        hop_s,
                        lit,
                        unlit,
                        dv_mps: (v_req - obs.v_hill_mps).norm(),
                        angle_rad: vp.angle(&r),
                        neighbor_m: obs
                            .neighbors
                            .iter()
                            .map(|nb| (nb.r_hill_m - vp).norm())
                            .fold(f64::INFINITY, f64::min),
                    });
                }
            }
            if !out.is_empty() {
                break;
            }
        }
        out
    }

    /// The first non-empty candidate set of `checks`, tried in order.
    fn first_candidates(
        &self,
        obs: &Observation,
        know: &Knowledge,
        me: DeputyId,
        hop_times: &[f64],
        checks: &[SunCheck],
    ) -> Vec<Candidate> {
        checks
            .iter()
            .map(|&sun| self.candidates(obs, know, me, hop_times, sun))
            .find(|c| !c.is_empty())
            .unwrap_or_default()
    }

    /// The baseline's choice: best greedy score at the configured hop time,
    /// among hops clear of the sun cone all the way if there are any.
    fn choose_greedy(&self, obs: &Observation, know: &Knowledge, me: DeputyId) -> Option<Target> {
        let t_arr = obs.t_s + self.hop_time_s;
        let hop = [self.hop_time_s];
        // Better a hop the RTA bends than none: with no target the deputy
        // would drift, maybe toward the chief.
        self.first_candidates(obs, know, me, &hop, &[SunCheck::Path, SunCheck::Off])
            .into_iter()
            .map(|c| {
                let score = c.lit + UNLIT_WEIGHT * c.unlit - DV_PENALTY_POINTS_PER_MPS * c.dv_mps;
                (score, c)
            })
            .fold(None::<(f64, Candidate)>, |best, (s, c)| match best {
                Some((bs, _)) if bs >= s => best,
                _ => Some((s, c)),
            })
            .map(|(_, c)| Target {
                viewpoint: Some(c.viewpoint),
                r_hill_m: c.r_hill_m,
                arrival_t_s: t_arr,
            })
    }

    /// The learned planner's choice: argmax Q over the candidates
    /// (ε-greedy while training), logged when recording.
    fn choose_learned(
        lp: &mut LearnedPlanner,
        cands: Vec<Candidate>,
        obs: &Observation,
        know: &Knowledge,
        max_time_s: f64,
    ) -> Option<Target> {
        if cands.is_empty() {
            return None;
        }
        let mut feats = Vec::with_capacity(cands.len() * PLANNER_FEAT_LEN);
        let mut best = (f64::NEG_INFINITY, 0);
        for (k, c) in cands.iter().enumerate() {
            let f = candidate_features(c, obs, know, max_time_s);
            let q = lp.q.forward(&f, &mut lp.ws)[0];
            if q > best.0 {
                best = (q, k);
            }
            feats.extend(f.iter().map(|&x| x as f32));
        }
        let chosen = if lp.epsilon > 0.0 && lp.rng.random::<f64>() < lp.epsilon {
            lp.rng.random_range(0..cands.len())
        } else {
            best.1
        };
        if lp.record {
            lp.log.push(PlannerDecision {
                t_s: obs.t_s,
                candidates: feats,
                chosen,
                ..Default::default()
            });
        }
        let c = &cands[chosen];
        Some(Target {
            viewpoint: Some(c.viewpoint),
            r_hill_m: c.r_hill_m,
            arrival_t_s: obs.t_s + c.hop_s,
        })
    }

    /// The planner's next target, if any.
    fn plan(&mut self, obs: &Observation, know: &Knowledge, me: DeputyId) -> Option<Target> {
        match &self.planner {
            Planner::Greedy => self.choose_greedy(obs, know, me),
            Planner::Learned(lp) => {
                let hops = lp.hop_times_s.clone();
                // Hops clear of the sun cone all the way if there are
                // any (each one through it is bent by the RTA's sun
                // keep-out, most of its interventions); else out of it on
                // arrival; else the hold (Self::thrust).
                let sun = [SunCheck::Path, SunCheck::Arrival];
                let cands = self.first_candidates(obs, know, me, &hops, &sun);
                let max_time = self.max_time_s;
                match &mut self.planner {
                    Planner::Learned(lp) => Self::choose_learned(lp, cands, obs, know, max_time),
                    Planner::Greedy => None,
                }
            }
        }
    }

    /// The decision log of a recording learned planner.
    pub fn planner_log_mut(&mut self) -> Option<&mut Vec<PlannerDecision>> {
        match &mut self.planner {
            Planner::Learned(lp) if lp.record => Some(&mut lp.log),
            _ => None,
        }
    }

    /// Is the viewpoint this deputy is flying to claimed by a peer whose
    /// claim outranks its own? Two deputies can pick the same viewpoint on
    /// the same tick, before either hears the other's intent: with noisy
    /// estimates each can find itself the nearer (the plant-sensor rule in
    /// [`Self::candidates`] is exact only for exact states). The claim that
    /// arrives first keeps it; on the same arrival tick, the lower id. Both
    /// sides see the same two intents, so exactly one yields. (A deputy
    /// holding where it is, see [`Self::thrust`], claims nothing to yield.)
    fn yields(&self, obs: &Observation, know: &Knowledge, me: DeputyId) -> bool {
        let Some((t, viewpoint)) = self.target.as_ref().and_then(|t| Some((t, t.viewpoint?)))
        else {
            return false;
        };
        let heading_there = self
            .viewpoints
            .get(usize::from(viewpoint))
            .is_some_and(|vp| *vp == t.r_hill_m);
        heading_there
            && know.peers().any(|(id, p)| {
                let (theirs, mine) = (p.intent.arrival_t_s, t.arrival_t_s);
                p.intent.viewpoint == viewpoint
                    && theirs > obs.t_s
                    && (theirs < mine - 0.5 * obs.dt_s
                        || ((theirs - mine).abs() <= 0.5 * obs.dt_s && *id < me))
            })
    }

    /// Thrust (Hill axes, N) for this tick.
    pub fn thrust(&mut self, obs: &Observation, know: &Knowledge, me: DeputyId) -> Vector3<f64> {
        let dt = obs.dt_s;
        let arrived = self
            .target
            .as_ref()
            .is_none_or(|t| obs.t_s >= t.arrival_t_s - 0.5 * dt);
        if arrived || self.yields(obs, know, me) || self.crosses_announced(obs, know, me) {
            if let Some(t) = self.plan(obs, know, me) {
                self.target = Some(t);
            } else if let Some(t) = self.target.as_mut() {
                // Nowhere better to go: hold this viewpoint for another hop.
                t.arrival_t_s = obs.t_s + self.hop_time_s;
                t.r_hill_m = obs.r_hill_m.normalize() * t.r_hill_m.norm();
            } else {
                // No viewpoint is this deputy's yet (each is nearer a
                // neighbour, see Self::candidates): hold where it is for a
                // hop. Left coasting, one drifted on at its start velocity,
                // was never nearest to a viewpoint, and flew back in from a
                // kilometre out, too fast to stop.
                self.target = Some(Target {
                    viewpoint: None,
                    r_hill_m: obs.r_hill_m,
                    arrival_t_s: obs.t_s + self.hop_time_s,
                });
            }
        }
        let Some(target) = self.target.as_ref() else {
            return Vector3::zeros();
        };
        let t_go = target.arrival_t_s - obs.t_s;
        let obs_now = || {
            nncs_obs(
                self.n,
                &obs.r_hill_m,
                &obs.v_hill_mps,
                &target.r_hill_m,
                t_go,
            )
        };
        match &mut self.flyer {
            Flyer::Nncs { net, ws } => {
                let a = greedy_action(net.forward(&obs_now(), ws), &NNCS_HEADS);
                return nncs_thrust(a, self.thrust_max_n);
            }
            Flyer::NncsF64 { net, ws } => {
                let a = greedy_action(net.forward(&obs_now(), ws), &NNCS_HEADS);
                return nncs_thrust(a, self.thrust_max_n);
            }
            Flyer::Cw => {}
        }
        // Close to arrival the CW inverse grows like 1/t_go: coast the last part.
        if t_go < (0.05 * self.hop_time_s).max(5.0 * dt) {
            return Vector3::zeros();
        }
        let Some(v_req) = transfer_velocity(self.n, &obs.r_hill_m, &target.r_hill_m, t_go) else {
            return Vector3::zeros();
        };
        let dv = v_req - obs.v_hill_mps;
        // The transfer's required velocity inherits the position error over
        // the time to go (δv ≈ δr/t_go): widen the deadband by it too.
        let position_noise_mps = 3.0 * 3f64.sqrt() * obs.sigma_r_m / t_go;
        if dv.norm() < obs.deadband_mps(self.deadband_mps) + position_noise_mps {
            return Vector3::zeros();
        }
        // Impulse spread over one tick, direction kept under per-axis saturation.
        let u = dv * (self.mass_kg / dt);
        let peak = u.amax();
        if peak > self.thrust_max_n {
            u * (self.thrust_max_n / peak)
        } else {
            u
        }
    }
}

#[cfg(test)]
mod tests;
