//! Truth-side safety accounting: what an observer of the real spacecraft
//! would count, measured by the world on the true state — never by a
//! deputy's own filter.

use super::{Event, EventKind, World};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Safety breaches measured on the **true** state by the world (the
/// dynamics server), never by a deputy's own filter: what an observer of
/// the real spacecraft would count. Positions are swept between samples
/// (closest approach along each step), speeds and Δv are checked at every
/// sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Breaches {
    /// Entries into the chief contact sphere (`safety.chief_collision_m`). Hard.
    pub chief_collision: u64,
    /// Entries into another deputy's collision sphere (`safety.deputy_collision_m`);
    /// a pair counts once in the world's total, once for each deputy in its own. Hard.
    pub deputy_collision: u64,
    /// Entries into the inspection crash radius (`safety.keep_out_m`). Hard.
    pub keep_out: u64,
    /// Crossings of the Δv budget (`rta.fuel_budget_mps`): 1 once a deputy
    /// has spent more than it. Hard.
    pub fuel_budget: u64,
    /// Docking: arrivals at the port faster than its speed limit. Hard.
    #[serde(default)]
    pub docking_crash: u64,
    /// Ticks at which the true speed exceeded the speed limit
    /// v0 + v1·‖r‖ (`[rta.params.speed_limit]`, reference defaults). Soft.
    pub speed_limit: u64,
    /// Ticks with a body rate relative to Hill's frame above
    /// `deputy.body_rate_max_radps` on some axis. Soft.
    pub body_rate: u64,
}

/// Minimum of ‖a + (b − a)s‖ for s ∈ [0, 1]: closest approach of a relative
/// position moving linearly over one step.
pub(super) fn segment_min_norm(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let d = b - a;
    let dd = d.norm_squared();
    let s = if dd > 0.0 {
        (-a.dot(&d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * s).norm()
}

impl Breaches {
    /// Breaches of hard constraints (collisions, the crash radius, the Δv
    /// budget, a docking crash).
    pub fn hard(&self) -> u64 {
        self.chief_collision
            + self.deputy_collision
            + self.keep_out
            + self.fuel_budget
            + self.docking_crash
    }
    pub fn add(&mut self, o: &Breaches) {
        self.chief_collision += o.chief_collision;
        self.deputy_collision += o.deputy_collision;
        self.keep_out += o.keep_out;
        self.fuel_budget += o.fuel_budget;
        self.docking_crash += o.docking_crash;
        self.speed_limit += o.speed_limit;
        self.body_rate += o.body_rate;
    }
}

impl World {
    /// Speed limit (inspection's; docking checks its own) and Δv budget on
    /// the true state, at the sample.
    pub(super) fn check_speed_and_budget(&mut self) {
        let (v0, v1) = self.speed_limit;
        let budget = self.sc.rta.fuel_budget_mps;
        let inspection = self.sc.mission.task == crate::scenario::Task::Inspection;
        for d in self.deputies.values_mut() {
            let r = d.x_hill.fixed_rows::<3>(0).norm();
            let v = d.x_hill.fixed_rows::<3>(3).norm();
            if inspection && v > v0 + v1 * r {
                d.breaches.speed_limit += 1;
                self.breaches.speed_limit += 1;
            }
            if d.delta_v_mps > budget && d.breaches.fuel_budget == 0 {
                d.breaches.fuel_budget = 1;
                self.breaches.fuel_budget += 1;
                self.events.push(Event {
                    t_s: self.t_s,
                    tick: self.tick,
                    kind: EventKind::FuelBudgetExceeded,
                    deputy: d.id.0,
                    other: None,
                    distance_m: None,
                });
            }
        }
    }
}
