//! The shared world: simulated time and the truth state of the chief and
//! every deputy, advanced one control tick at a time. No I/O here: the
//! plant-bus server (`halo-dynamics`) and the in-process mission drive it
//! through [`crate::lockstep`], and the benchmarks drive it directly.

use crate::scenario::{Scenario, Task, TranslationModel};
use halo_physics::attitude::{RigidBody, WheelLimits, Wheels};
use halo_physics::chief::initial_body;
use halo_physics::constants::{G0_MPS2, SPEED_LIMIT_V0_MPS, SPEED_LIMIT_V1_PER_N};
use halo_physics::cwh::{CwhStep, State6};
use halo_physics::inspection::{Camera, CameraPointing, Points, Seen};
use halo_physics::orbit::{circular_chief, perturbation, rk4_step, EciState, HillFrame};
use halo_physics::random::{random_unit, stream_seed};
use halo_physics::sun::sun_hill;
use halo_proto::sim::DeputyLink;
use halo_proto::DeputyId;
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

mod actuation;
mod breaches;
mod docking;
mod sensors;
#[cfg(test)]
mod tests;

use breaches::segment_min_norm;
pub use breaches::Breaches;
pub use docking::Approach;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    Joined,
    Rejoined,
    Lost,
    ChiefCollision,
    DeputyCollision,
    KeepOutEntry,
    /// The deputy's Δv passed `rta.fuel_budget_mps` (truth accounting).
    FuelBudgetExceeded,
    /// Docking: reached the port under its speed limit.
    Docked,
    /// Docking: reached the port faster than its speed limit (hard).
    DockingCrash,
    /// Docking: drifted beyond the task's bounds.
    OutOfBounds,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub t_s: f64,
    pub tick: u64,
    pub kind: EventKind,
    pub deputy: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
}

/// Truth and bookkeeping of one deputy.
#[derive(Debug, Clone)]
pub struct Deputy {
    pub id: DeputyId,
    pub x_hill: State6,
    eci: Option<EciState>,
    pub body: RigidBody,
    pub wheels: Wheels,
    pub delta_v_mps: f64,
    seen: Seen,
    pub points_inspected: u32,
    new_points: Vec<u16>,
    pub min_chief_distance_m: f64,
    pub min_deputy_distance_m: f64,
    pub link: DeputyLink,
    pub joined_at_s: f64,
    pub lost_at_s: Option<f64>,
    pub initial_state: State6,
    pub late_ticks: u64,
    /// Late ticks flown on the deputy's last command (held, `clock.hold_ticks`).
    pub held_ticks: u64,
    /// Late ticks flown with zero thrust and torque (nothing held any more).
    pub zeroed_ticks: u64,
    /// Longest run of consecutive late ticks, and of consecutive held ones
    /// (the hold rule bounds the second by `clock.hold_ticks`).
    pub longest_late_run: u64,
    pub longest_held_run: u64,
    late_run: u64,
    held_run: u64,
    pub commands_received: u64,
    pub body_rate_exceedances: u64,
    /// Propellant used, kg: Σ‖u‖₁·dt/(Isp·g0) (one thruster per axis direction).
    pub fuel_used_kg: f64,
    pub keep_out_entries: u32,
    pub temperature_k: f64,
    pub battery_j: f64,
    pub max_temperature_k: f64,
    pub min_battery_j: f64,
    in_chief_collision: bool,
    in_keep_out: bool,
    noise: ChaCha8Rng,
    pub breaches: Breaches,
    /// The docking approach (`mission.task = "docking"` only).
    pub approach: Option<Approach>,
    /// Thrust commands on their way to the thrusters
    /// (`deputy.thrust_latency_ticks`), oldest first.
    thrust_in_flight: std::collections::VecDeque<Vector3<f64>>,
}

impl Deputy {
    /// Docked or crashed at the docking port: it flies no more.
    pub fn at_port(&self) -> bool {
        self.approach.is_some_and(|a| a.at_port())
    }

    /// Propulsion bookkeeping for one tick of thrust `u` (N, held for `dt`).
    fn account(&mut self, u: &Vector3<f64>, mass: f64, dt: f64, isp_g0: f64) {
        let impulse = u.abs().sum() * dt;
        // Δv = Σ ‖u‖₁/m·dt (reference §2).
        self.delta_v_mps += impulse / mass;
        // Propellant ṁ = F/(Isp·g0) per firing thruster (Sutton, Rocket Propulsion Elements, eq. 2-5).
        self.fuel_used_kg += impulse / isp_g0;
    }
}

/// Saturated actuator command for one tick.
#[derive(Debug, Clone, Copy, Default)]
pub struct Actuation {
    pub thrust_hill_n: Vector3<f64>,
    pub torque_body_nm: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeputyReport {
    pub id: u32,
    pub status: DeputyLink,
    pub joined_at_s: f64,
    pub lost_at_s: Option<f64>,
    pub initial_state: [f64; 6],
    pub final_state: [f64; 6],
    pub delta_v_mps: f64,
    pub points_inspected: u32,
    pub min_chief_distance_m: f64,
    pub min_deputy_distance_m: Option<f64>,
    pub late_ticks: u64,
    /// Late ticks flown on the deputy's last command (held, `clock.hold_ticks`).
    pub held_ticks: u64,
    /// Late ticks flown with zero thrust and torque (nothing held any more).
    pub zeroed_ticks: u64,
    /// Longest run of consecutive late ticks (a hung or stopped deputy).
    #[serde(default)]
    pub longest_late_run: u64,
    /// Longest run of consecutive ticks flown on a held command
    /// (never more than `clock.hold_ticks`).
    #[serde(default)]
    pub longest_held_run: u64,
    pub commands_received: u64,
    pub body_rate_exceedances: u64,
    pub fuel_used_kg: f64,
    pub keep_out_entries: u32,
    pub max_temperature_k: f64,
    pub min_battery_fraction: f64,
    /// Safety breaches on this deputy's true state.
    pub breaches: Breaches,
    /// How its docking approach went (docking missions only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach: Option<Approach>,
}

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("deputy {0} is already flying with a live process; a second process with the same id is ignored")]
    DuplicateLive(DeputyId),
}

pub struct World {
    sc: Scenario,
    n: f64,
    dt: f64,
    pub tick: u64,
    pub t_s: f64,
    cwh: CwhStep,
    chief_eci: Option<EciState>,
    frame: Option<HillFrame>,
    q_hill_to_inertial: UnitQuaternion<f64>,
    pub chief: RigidBody,
    theta0: f64,
    points: Points,
    /// Points any deputy has seen.
    seen_any: Seen,
    camera: Camera,
    limits: WheelLimits,
    deputies: BTreeMap<DeputyId, Deputy>,
    pair_in_collision: BTreeSet<(DeputyId, DeputyId)>,
    pub events: Vec<Event>,
    pub collisions: u32,
    /// Breaches over the whole fleet (a deputy pair's collision counted once).
    pub breaches: Breaches,
    /// Speed limit the truth is checked against: v0 (m/s), v1 (1/s).
    speed_limit: (f64, f64),
    /// Scratch: positions at the start of the current step.
    r_before: Vec<(DeputyId, Vector3<f64>)>,
}

fn to_arr6(x: &State6) -> [f64; 6] {
    [x[0], x[1], x[2], x[3], x[4], x[5]]
}

impl World {
    pub fn new(sc: Scenario) -> Self {
        let n = sc.dynamics.mean_motion_radps;
        let dt = sc.mission.dt_s;
        let cwh = CwhStep::new(n, dt, sc.deputy.mass_kg);
        let (chief_eci, frame) = match sc.dynamics.model {
            TranslationModel::Cwh => (None, None),
            TranslationModel::J2 => {
                let c = circular_chief(n, sc.dynamics.inclination_deg.to_radians());
                let f = HillFrame::of(&c, &perturbation(&c, true));
                (Some(c), Some(f))
            }
        };
        let (q_hill_to_inertial, w_hill) = match &frame {
            None => (UnitQuaternion::identity(), Vector3::new(0.0, 0.0, n)),
            Some(f) => (hill_to_inertial(f), f.w_hill_radps),
        };
        let chief = initial_body(
            sc.chief.tumble,
            Vector3::from(sc.chief.inertia_kgm2),
            q_hill_to_inertial,
            w_hill,
            sc.chief.rate_radps,
        );
        let theta0 = sc.sun.theta0_rad.unwrap_or_else(|| {
            ChaCha8Rng::seed_from_u64(stream_seed(sc.mission.seed, 0))
                .random_range(0.0..std::f64::consts::TAU)
        });
        let points = Points::new(sc.inspection.points, sc.inspection.sphere_radius_m);
        let camera = Camera {
            half_fov_rad: sc.inspection.fov_deg.to_radians() / 2.0,
            sphere_radius_m: sc.inspection.sphere_radius_m,
        };
        let limits = WheelLimits {
            torque_max_nm: sc.deputy.torque_max_nm,
            wheel_inertia_kgm2: sc.deputy.wheel_inertia_kgm2,
            wheel_speed_max_radps: sc.deputy.wheel_speed_max_radps,
            wheel_accel_max_radps2: sc.deputy.wheel_accel_max_radps2,
        };
        let np = points.len();
        let sl = sc.rta.params.get("speed_limit");
        let speed_limit = (
            sl.and_then(|p| p.get("v0_mps").copied())
                .unwrap_or(SPEED_LIMIT_V0_MPS),
            sl.and_then(|p| p.get("v1_per_s").copied())
                .unwrap_or(SPEED_LIMIT_V1_PER_N * n),
        );
        let mut w = Self {
            sc,
            n,
            dt,
            tick: 0,
            t_s: 0.0,
            cwh,
            chief_eci,
            frame,
            q_hill_to_inertial,
            chief,
            theta0,
            points,
            seen_any: Seen::new(np),
            camera,
            limits,
            deputies: BTreeMap::new(),
            pair_in_collision: BTreeSet::new(),
            events: Vec::new(),
            collisions: 0,
            breaches: Breaches::default(),
            speed_limit,
            r_before: Vec::new(),
        };
        w.refresh_points();
        w
    }

    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }
    pub fn sun_theta0_rad(&self) -> f64 {
        self.theta0
    }
    pub fn sun_hill(&self) -> Vector3<f64> {
        sun_hill(self.theta0, self.n, self.t_s)
    }
    pub fn q_chief_to_hill(&self) -> UnitQuaternion<f64> {
        self.q_hill_to_inertial.inverse() * self.chief.q_body_to_inertial
    }
    pub fn coverage_fraction(&self) -> f64 {
        self.seen_any.fraction()
    }
    pub fn deputy(&self, id: DeputyId) -> Option<&Deputy> {
        self.deputies.get(&id)
    }

    /// Give every deputy's sensor noise a fresh stream, from `salt`: a
    /// prediction from this world (`halo ground coa`) cannot know the
    /// noise the flight will draw. Without sensor noise it changes nothing.
    pub fn reseed_noise(&mut self, salt: u64) {
        for d in self.deputies.values_mut() {
            d.noise = ChaCha8Rng::seed_from_u64(stream_seed(
                self.sc.mission.seed ^ salt,
                d.id.0 as u64 + 1,
            ));
        }
    }
    pub fn deputies(&self) -> impl Iterator<Item = &Deputy> {
        self.deputies.values()
    }
    pub fn live_ids(&self) -> Vec<DeputyId> {
        self.deputies
            .values()
            .filter(|d| d.link != DeputyLink::Lost)
            .map(|d| d.id)
            .collect()
    }

    fn refresh_points(&mut self) {
        let q = self.q_chief_to_hill();
        self.points.orient(&q);
    }

    fn push_event(
        &mut self,
        kind: EventKind,
        deputy: DeputyId,
        other: Option<DeputyId>,
        distance_m: Option<f64>,
    ) {
        self.events.push(Event {
            t_s: self.t_s,
            tick: self.tick,
            kind,
            deputy: deputy.0,
            other: other.map(|o| o.0),
            distance_m,
        });
    }

    /// The initial Hill state `id` gets on first join: explicit from the
    /// scenario, else random from (seed, id), resampled away from deputies
    /// already flying.
    fn initial_state(&self, id: DeputyId, rng: &mut ChaCha8Rng) -> State6 {
        if let Some(d) = self.sc.initial.deputy.iter().find(|d| d.id == id.0) {
            return Vector6::from_row_slice(&d.state);
        }
        let ini = &self.sc.initial;
        let mut best = Vector6::zeros();
        for _ in 0..100 {
            let r = random_unit(rng) * rng.random_range(ini.radius_min_m..=ini.radius_max_m);
            let v = random_unit(rng) * rng.random_range(0.0..=ini.speed_max_mps);
            best = Vector6::new(r[0], r[1], r[2], v[0], v[1], v[2]);
            let clear = self.deputies.values().all(|d| {
                (d.x_hill.fixed_rows::<3>(0) - r).norm() > 2.0 * self.sc.safety.deputy_collision_m
            });
            if clear {
                break;
            }
        }
        best
    }

    /// A deputy's process appeared. A new id gets a spacecraft; a lost id
    /// (its flight software restarted) takes its drifting spacecraft back.
    pub fn join(&mut self, id: DeputyId) -> Result<(), WorldError> {
        if let Some(d) = self.deputies.get_mut(&id) {
            if d.link != DeputyLink::Lost {
                return Err(WorldError::DuplicateLive(id));
            }
            d.link = DeputyLink::Live;
            d.lost_at_s = None;
            self.push_event(EventKind::Rejoined, id, None, None);
            return Ok(());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(self.sc.mission.seed, id.0 as u64 + 1));
        let x = self.initial_state(id, &mut rng);
        let r = x.fixed_rows::<3>(0).into_owned();
        // Start pointing the camera (body +x) at the chief, at rest in Hill's frame.
        let to_chief = -r.normalize();
        let q_body_to_hill = UnitQuaternion::rotation_between(&Vector3::x(), &to_chief)
            .unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
            });
        let q_body_to_inertial = self.q_hill_to_inertial * q_body_to_hill;
        let w_hill_inertial = self
            .frame
            .map(|f| f.w_hill_radps)
            .unwrap_or(Vector3::new(0.0, 0.0, self.n));
        let w_body = q_body_to_hill.inverse() * w_hill_inertial;
        let eci = match (&self.chief_eci, &self.frame) {
            (Some(c), Some(f)) => Some(f.from_hill(c, &x)),
            _ => None,
        };
        let np = self.points.len();
        let dep = Deputy {
            id,
            x_hill: x,
            eci,
            body: RigidBody::new(
                q_body_to_inertial,
                w_body,
                Vector3::from(self.sc.deputy.inertia_kgm2),
            ),
            wheels: Wheels::default(),
            delta_v_mps: 0.0,
            seen: Seen::new(np),
            points_inspected: 0,
            new_points: Vec::new(),
            min_chief_distance_m: r.norm(),
            min_deputy_distance_m: f64::INFINITY,
            link: DeputyLink::Live,
            joined_at_s: self.t_s,
            lost_at_s: None,
            initial_state: x,
            late_ticks: 0,
            held_ticks: 0,
            zeroed_ticks: 0,
            longest_late_run: 0,
            longest_held_run: 0,
            late_run: 0,
            held_run: 0,
            commands_received: 0,
            body_rate_exceedances: 0,
            fuel_used_kg: 0.0,
            keep_out_entries: 0,
            temperature_k: self.sc.thermal_power.initial_temperature_k,
            battery_j: self.sc.thermal_power.initial_charge
                * self.sc.thermal_power.battery_capacity_j,
            max_temperature_k: self.sc.thermal_power.initial_temperature_k,
            min_battery_j: self.sc.thermal_power.initial_charge
                * self.sc.thermal_power.battery_capacity_j,
            thrust_in_flight: std::collections::VecDeque::new(),
            in_chief_collision: false,
            in_keep_out: r.norm() < self.sc.safety.keep_out_m,
            approach: (self.sc.mission.task == Task::Docking)
                .then(|| Approach::start(self.n, r.norm(), x.fixed_rows::<3>(3).norm())),
            noise: ChaCha8Rng::seed_from_u64(stream_seed(
                self.sc.mission.seed ^ 0xA5A5,
                id.0 as u64 + 1,
            )),
            breaches: Breaches::default(),
        };
        self.deputies.insert(id, dep);
        self.push_event(EventKind::Joined, id, None, None);
        // Distances at the join instant only (no previous step to sweep).
        self.r_before.clear();
        self.update_pair_distances();
        Ok(())
    }

    /// A deputy's process is gone. Its spacecraft stays and drifts.
    pub fn lose(&mut self, id: DeputyId) {
        let t = self.t_s;
        if let Some(d) = self.deputies.get_mut(&id) {
            if d.link != DeputyLink::Lost {
                d.link = DeputyLink::Lost;
                d.lost_at_s = Some(t);
                self.push_event(EventKind::Lost, id, None, None);
            }
        }
    }

    /// Record a deputy's link state for the last tick (live or late).
    pub fn mark(&mut self, id: DeputyId, answered: bool) {
        if let Some(d) = self.deputies.get_mut(&id) {
            if d.link == DeputyLink::Lost {
                return;
            }
            if answered {
                d.commands_received += 1;
                d.link = DeputyLink::Live;
                d.late_run = 0;
                d.held_run = 0;
            } else {
                d.late_ticks += 1;
                d.late_run += 1;
                d.longest_late_run = d.longest_late_run.max(d.late_run);
                d.link = DeputyLink::Late;
            }
        }
    }

    /// A late deputy flew its held command (`held`) or zero thrust this tick.
    pub fn count_missing(&mut self, id: DeputyId, held: bool) {
        if let Some(d) = self.deputies.get_mut(&id) {
            if held {
                d.held_ticks += 1;
                d.held_run += 1;
                d.longest_held_run = d.longest_held_run.max(d.held_run);
            } else {
                d.zeroed_ticks += 1;
            }
        }
    }

    /// Advance one tick. Deputies absent from `act` get zero thrust and torque.
    pub fn step(&mut self, act: &BTreeMap<DeputyId, Actuation>) {
        let act = &self.delay_thrust(act);
        let dt = self.dt;
        let mass = self.sc.deputy.mass_kg;
        let isp_g0 = self.sc.deputy.isp_s * G0_MPS2;
        self.r_before.clear();
        for d in self.deputies.values() {
            self.r_before
                .push((d.id, d.x_hill.fixed_rows::<3>(0).into_owned()));
        }
        // Translation.
        match (self.chief_eci, self.frame) {
            (None, _) => {
                for d in self.deputies.values_mut().filter(|d| !d.at_port()) {
                    let a = act.get(&d.id).copied().unwrap_or_default();
                    d.x_hill = self.cwh.step(&d.x_hill, &a.thrust_hill_n);
                    d.account(&a.thrust_hill_n, mass, dt, isp_g0);
                }
            }
            (Some(mut chief), _) => {
                let sub = (dt / self.sc.dynamics.integrator_step_s).ceil().max(1.0) as usize;
                let h = dt / sub as f64;
                let mut deps: Vec<(DeputyId, EciState, Vector3<f64>)> = self
                    .deputies
                    .values()
                    .filter(|d| !d.at_port())
                    .filter_map(|d| {
                        d.eci.map(|e| {
                            (
                                d.id,
                                e,
                                act.get(&d.id).copied().unwrap_or_default().thrust_hill_n,
                            )
                        })
                    })
                    .collect();
                for _ in 0..sub {
                    let f = HillFrame::of(&chief, &perturbation(&chief, true));
                    for (_, e, u) in deps.iter_mut() {
                        let a_eci = f.r_eci_to_hill.transpose() * (*u / mass);
                        *e = rk4_step(e, &a_eci, h, true);
                    }
                    chief = rk4_step(&chief, &Vector3::zeros(), h, true);
                }
                let f = HillFrame::of(&chief, &perturbation(&chief, true));
                for (id, e, u) in deps {
                    if let Some(d) = self.deputies.get_mut(&id) {
                        d.eci = Some(e);
                        d.x_hill = f.to_hill(&chief, &e);
                        d.account(&u, mass, dt, isp_g0);
                    }
                }
                // A deputy at the docking port stays there, at rest in Hill's frame.
                for d in self.deputies.values_mut().filter(|d| d.at_port()) {
                    d.eci = Some(f.from_hill(&chief, &d.x_hill));
                }
                self.chief_eci = Some(chief);
                self.frame = Some(f);
            }
        }
        // Attitude (deputies with wheels, chief torque-free).
        let sub = (dt / self.sc.dynamics.attitude_step_s).ceil().max(1.0) as usize;
        let h = dt / sub as f64;
        for d in self.deputies.values_mut() {
            let tau_cmd = act.get(&d.id).copied().unwrap_or_default().torque_body_nm;
            for _ in 0..sub {
                let tau = d.wheels.achievable(&self.limits, &tau_cmd);
                d.body.step(&mut d.wheels, &tau, h);
            }
        }
        let mut no_wheels = Wheels::default();
        for _ in 0..sub {
            self.chief.step(&mut no_wheels, &Vector3::zeros(), h);
        }
        self.tick += 1;
        self.t_s = self.tick as f64 * dt;
        self.q_hill_to_inertial = match &self.frame {
            None => UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.n * self.t_s),
            Some(f) => hill_to_inertial(f),
        };
        self.check_rates();
        self.update_thermal_power();
        match self.sc.mission.task {
            Task::Inspection => self.check_chief_distances(),
            Task::Docking => self.check_docking(),
        }
        self.update_pair_distances();
        self.check_speed_and_budget();
        self.inspect();
    }

    fn update_thermal_power(&mut self) {
        let tp = self.sc.thermal_power;
        let sun = self.sun_hill();
        let q_inertial_to_hill = self.q_hill_to_inertial.inverse();
        for d in self.deputies.values_mut() {
            let q = q_inertial_to_hill * d.body.q_body_to_inertial;
            let (t, e) = tp.step(
                d.temperature_k,
                d.battery_j,
                &(q * Vector3::x()),
                &(q * Vector3::z()),
                &sun,
                self.dt,
            );
            d.temperature_k = t;
            d.battery_j = e;
            d.max_temperature_k = d.max_temperature_k.max(t);
            d.min_battery_j = d.min_battery_j.min(e);
        }
    }

    fn check_rates(&mut self) {
        let w_hill = self
            .frame
            .map(|f| f.w_hill_radps)
            .unwrap_or(Vector3::new(0.0, 0.0, self.n));
        let lim = self.sc.deputy.body_rate_max_radps;
        for d in self.deputies.values_mut() {
            let q_body_to_hill = self.q_hill_to_inertial.inverse() * d.body.q_body_to_inertial;
            // ω_body_rel_hill = ω_body − R_hill_to_body ω_hill (reference §3).
            let w_rel = d.body.w_body_radps - q_body_to_hill.inverse() * w_hill;
            if w_rel.amax() > lim {
                d.body_rate_exceedances += 1;
                d.breaches.body_rate += 1;
                self.breaches.body_rate += 1;
            }
        }
    }

    fn check_chief_distances(&mut self) {
        let lim = self.sc.safety.chief_collision_m;
        let keep_out = self.sc.safety.keep_out_m;
        let mut hits = Vec::new();
        for (id, r0) in &self.r_before {
            if let Some(d) = self.deputies.get_mut(id) {
                let r1 = d.x_hill.fixed_rows::<3>(0).into_owned();
                let m = segment_min_norm(r0, &r1);
                d.min_chief_distance_m = d.min_chief_distance_m.min(m);
                // One event per entry into each sphere (also when a whole
                // pass happens within one step).
                if m < lim && !d.in_chief_collision {
                    hits.push((*id, m, EventKind::ChiefCollision));
                }
                if m < keep_out && !d.in_keep_out {
                    d.keep_out_entries += 1;
                    hits.push((*id, m, EventKind::KeepOutEntry));
                }
                d.in_chief_collision = r1.norm() < lim;
                d.in_keep_out = r1.norm() < keep_out;
            }
        }
        for (id, m, kind) in hits {
            let b = match kind {
                EventKind::ChiefCollision => {
                    self.collisions += 1;
                    self.breaches.chief_collision += 1;
                    Breaches {
                        chief_collision: 1,
                        ..Default::default()
                    }
                }
                _ => {
                    self.breaches.keep_out += 1;
                    Breaches {
                        keep_out: 1,
                        ..Default::default()
                    }
                }
            };
            if let Some(d) = self.deputies.get_mut(&id) {
                d.breaches.add(&b);
            }
            self.push_event(kind, id, None, Some(m));
        }
    }

    fn update_pair_distances(&mut self) {
        let lim = self.sc.safety.deputy_collision_m;
        let ids: Vec<DeputyId> = self.deputies.keys().copied().collect();
        let before: BTreeMap<DeputyId, Vector3<f64>> = self.r_before.iter().copied().collect();
        let mut hits = Vec::new();
        for (i, a) in ids.iter().enumerate() {
            for b in &ids[i + 1..] {
                let (ra1, rb1) = (
                    self.deputies[a].x_hill.fixed_rows::<3>(0).into_owned(),
                    self.deputies[b].x_hill.fixed_rows::<3>(0).into_owned(),
                );
                let rel1 = ra1 - rb1;
                let rel0 = match (before.get(a), before.get(b)) {
                    (Some(x), Some(y)) => x - y,
                    _ => rel1,
                };
                let m = segment_min_norm(&rel0, &rel1);
                for id in [a, b] {
                    if let Some(d) = self.deputies.get_mut(id) {
                        d.min_deputy_distance_m = d.min_deputy_distance_m.min(m);
                    }
                }
                let key = (*a, *b);
                if m < lim && !self.pair_in_collision.contains(&key) {
                    hits.push((key, m));
                }
                if rel1.norm() < lim {
                    self.pair_in_collision.insert(key);
                } else {
                    self.pair_in_collision.remove(&key);
                }
            }
        }
        for ((a, b), m) in hits {
            self.collisions += 1;
            self.breaches.deputy_collision += 1;
            for id in [a, b] {
                if let Some(d) = self.deputies.get_mut(&id) {
                    d.breaches.deputy_collision += 1;
                }
            }
            self.push_event(EventKind::DeputyCollision, a, Some(b), Some(m));
        }
    }

    fn inspect(&mut self) {
        self.refresh_points();
        let sun = self.sun_hill();
        let q_inertial_to_hill = self.q_hill_to_inertial.inverse();
        let (points, camera, seen_any) = (&self.points, &self.camera, &mut self.seen_any);
        for d in self.deputies.values_mut() {
            d.new_points.clear();
            let r = d.x_hill.fixed_rows::<3>(0).into_owned();
            let boresight = match self.sc.inspection.camera {
                CameraPointing::ChiefPointing => -r.normalize(),
                CameraPointing::Body => {
                    (q_inertial_to_hill * d.body.q_body_to_inertial) * Vector3::x()
                }
            };
            let new_points = &mut d.new_points;
            d.points_inspected += points.inspect(&mut d.seen, camera, &r, &boresight, &sun, |i| {
                new_points.push(i as u16);
                seen_any.mark(i);
            });
        }
    }

    /// Per-deputy results, in id order.
    pub fn deputy_reports(&self) -> Vec<DeputyReport> {
        self.deputies
            .values()
            .map(|d| DeputyReport {
                id: d.id.0,
                status: d.link,
                joined_at_s: d.joined_at_s,
                lost_at_s: d.lost_at_s,
                initial_state: to_arr6(&d.initial_state),
                final_state: to_arr6(&d.x_hill),
                delta_v_mps: d.delta_v_mps,
                points_inspected: d.points_inspected,
                min_chief_distance_m: d.min_chief_distance_m,
                min_deputy_distance_m: d
                    .min_deputy_distance_m
                    .is_finite()
                    .then_some(d.min_deputy_distance_m),
                late_ticks: d.late_ticks,
                held_ticks: d.held_ticks,
                zeroed_ticks: d.zeroed_ticks,
                longest_late_run: d.longest_late_run,
                longest_held_run: d.longest_held_run,
                commands_received: d.commands_received,
                body_rate_exceedances: d.body_rate_exceedances,
                fuel_used_kg: d.fuel_used_kg,
                keep_out_entries: d.keep_out_entries,
                max_temperature_k: d.max_temperature_k,
                min_battery_fraction: d.min_battery_j / self.sc.thermal_power.battery_capacity_j,
                breaches: d.breaches,
                approach: d.approach,
            })
            .collect()
    }
}

fn hill_to_inertial(f: &HillFrame) -> UnitQuaternion<f64> {
    let r = nalgebra::Rotation3::from_matrix_unchecked(f.r_eci_to_hill.transpose());
    UnitQuaternion::from_rotation_matrix(&r)
}
