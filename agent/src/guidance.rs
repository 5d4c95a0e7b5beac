//! The classical baseline: waypoint guidance over preset viewpoints.
//!
//! Viewpoints are the 20 vertices of a dodecahedron around the chief. On
//! arrival at one, the deputy picks the next greedily: the most inspection
//! points not yet known seen that will be visible and lit from it at
//! arrival, less a Δv penalty, among viewpoints within a hop angle, not
//! claimed by a peer (fleet channel), closer to this deputy than to any
//! sensed neighbour (plant sensors: works without radio), whose free-drift
//! transfer stays clear of the chief and of every neighbour's coasting
//! path. It then flies a
//! CW two-impulse transfer of fixed duration, re-targeting every tick
//! (closed loop), with the arrival burn merged into the next departure.

use crate::knowledge::Knowledge;
use crate::observation::Observation;
use halo_dynamics::cwh::{free_drift, transfer_velocity};
use halo_dynamics::inspection::{fibonacci_points, Camera};
use halo_dynamics::scenario::Scenario;
use halo_proto::DeputyId;
use nalgebra::{UnitQuaternion, Vector3, Vector6};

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

#[derive(Debug, Clone)]
pub struct Target {
    pub viewpoint: u16,
    pub r_hill_m: Vector3<f64>,
    pub arrival_t_s: f64,
}

#[derive(Debug, Clone)]
pub struct Baseline {
    n: f64,
    mass_kg: f64,
    thrust_max_n: f64,
    hop_time_s: f64,
    max_hop_cos: f64,
    min_pass_m: f64,
    deadband_mps: f64,
    keep_clear_m: f64,
    viewpoints: Vec<Vector3<f64>>,
    points_body: Vec<Vector3<f64>>,
    camera: Camera,
    pub target: Option<Target>,
}

impl Baseline {
    pub fn new(sc: &Scenario) -> Self {
        let g = &sc.guidance;
        Self {
            n: sc.dynamics.mean_motion_radps,
            mass_kg: sc.deputy.mass_kg,
            thrust_max_n: sc.deputy.thrust_max_n,
            hop_time_s: g.hop_time_s,
            max_hop_cos: g.max_hop_angle_deg.to_radians().cos(),
            min_pass_m: g.min_pass_distance_m.max(sc.safety.chief_collision_m),
            deadband_mps: g.deadband_mps,
            keep_clear_m: 2.0 * sc.safety.deputy_collision_m,
            viewpoints: dodecahedron(g.viewpoint_radius_m),
            points_body: fibonacci_points(sc.inspection.points, sc.inspection.sphere_radius_m),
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

    /// Greedy score of viewpoint `vp` reached at `t + dt`.
    fn gain(&self, know: &Knowledge, obs: &Observation, vp: &Vector3<f64>, dt: f64) -> f64 {
        let (q, sun) = self.predict(obs, dt);
        let r = q.to_rotation_matrix();
        let at_chief = -vp.normalize();
        let mut lit = 0.0;
        let mut unlit = 0.0;
        for (i, p_body) in self.points_body.iter().enumerate() {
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
        lit + UNLIT_WEIGHT * unlit
    }

    /// Does the free-drift transfer from (r, v) stay clear of the chief?
    fn clear_path(&self, r: &Vector3<f64>, v: &Vector3<f64>, t: f64) -> bool {
        let x0 = Vector6::new(r[0], r[1], r[2], v[0], v[1], v[2]);
        (1..=30).all(|k| {
            free_drift(self.n, &x0, t * k as f64 / 30.0)
                .fixed_rows::<3>(0)
                .norm()
                >= self.min_pass_m
        })
    }

    /// Does the transfer stay `keep_clear_m` from every sensed neighbour,
    /// assuming they coast (they do between their own burns)?
    fn clear_of_neighbors(&self, obs: &Observation, v_req: &Vector3<f64>) -> bool {
        let r = obs.r_hill_m;
        let me = Vector6::new(r[0], r[1], r[2], v_req[0], v_req[1], v_req[2]);
        obs.neighbors.iter().all(|nb| {
            let x = Vector6::new(
                nb.r_hill_m[0],
                nb.r_hill_m[1],
                nb.r_hill_m[2],
                nb.v_hill_mps[0],
                nb.v_hill_mps[1],
                nb.v_hill_mps[2],
            );
            (1..=30).all(|k| {
                let t = self.hop_time_s * k as f64 / 30.0;
                (free_drift(self.n, &me, t) - free_drift(self.n, &x, t))
                    .fixed_rows::<3>(0)
                    .norm()
                    >= self.keep_clear_m
            })
        })
    }

    fn choose(&self, obs: &Observation, know: &Knowledge, me: DeputyId) -> Option<Target> {
        let r = obs.r_hill_m;
        let dir = r.normalize();
        let current = self.target.as_ref().map(|t| t.viewpoint);
        let t_arr = obs.t_s + self.hop_time_s;
        let mut best: Option<(f64, Target)> = None;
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
                let Some(v_req) = transfer_velocity(self.n, &r, vp, self.hop_time_s) else {
                    continue;
                };
                if !self.clear_path(&r, &v_req, self.hop_time_s)
                    || !self.clear_of_neighbors(obs, &v_req)
                {
                    continue;
                }
                let dv = (v_req - obs.v_hill_mps).norm();
                let score =
                    self.gain(know, obs, vp, self.hop_time_s) - DV_PENALTY_POINTS_PER_MPS * dv;
                let better = best.as_ref().is_none_or(|(s, _)| score > *s);
                if better {
                    best = Some((
                        score,
                        Target {
                            viewpoint: i16,
                            r_hill_m: *vp,
                            arrival_t_s: t_arr,
                        },
                    ));
                }
            }
            if best.is_some() {
                break;
            }
        }
        best.map(|(_, t)| t)
    }

    /// Thrust (Hill axes, N) for this tick.
    pub fn thrust(&mut self, obs: &Observation, know: &Knowledge, me: DeputyId) -> Vector3<f64> {
        let dt = obs.dt_s;
        let arrived = self
            .target
            .as_ref()
            .is_none_or(|t| obs.t_s >= t.arrival_t_s - 0.5 * dt);
        if arrived {
            if let Some(t) = self.choose(obs, know, me) {
                self.target = Some(t);
            } else if let Some(t) = self.target.as_mut() {
                // Nowhere better to go: hold this viewpoint for another hop.
                t.arrival_t_s = obs.t_s + self.hop_time_s;
                t.r_hill_m = obs.r_hill_m.normalize() * t.r_hill_m.norm();
            }
        }
        let Some(target) = self.target.as_ref() else {
            return Vector3::zeros();
        };
        let t_go = target.arrival_t_s - obs.t_s;
        // Close to arrival the CW inverse grows like 1/t_go: coast the last part.
        if t_go < (0.05 * self.hop_time_s).max(5.0 * dt) {
            return Vector3::zeros();
        }
        let Some(v_req) = transfer_velocity(self.n, &obs.r_hill_m, &target.r_hill_m, t_go) else {
            return Vector3::zeros();
        };
        let dv = v_req - obs.v_hill_mps;
        if dv.norm() < self.deadband_mps {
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
mod tests {
    use super::*;

    #[test]
    fn dodecahedron_has_20_vertices_with_three_neighbours_each() {
        let v = dodecahedron(50.0);
        assert_eq!(v.len(), 20);
        assert!(v.iter().all(|p| (p.norm() - 50.0).abs() < 1e-9));
        // Edge angle of the dodecahedron: 41.81°.
        let edge = 41.81f64.to_radians();
        for a in &v {
            let k = v
                .iter()
                .filter(|b| (a.angle(b) - edge).abs() < 1e-3)
                .count();
            assert_eq!(k, 3);
        }
    }
}
