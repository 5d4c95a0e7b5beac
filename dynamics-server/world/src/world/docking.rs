//! The docking task on the truth (`mission.task = "docking"`): where each
//! approach ends and the docking speed limit, judged by the world on the
//! true state ([`halo_physics::docking`]).
//!
//! * An approach ends when the deputy comes within 0.5 m of the chief
//!   (swept along the step, as every distance the world checks): docked
//!   at or under the port's limit (0.2 m/s), a crash (a hard breach)
//!   faster; or when it drifts beyond 1000 m (out of bounds).
//! * A docked or crashed deputy stays where it touched, at rest in Hill's
//!   frame, and its thrusters are not fired again (its Δv stops).
//! * The speed limit ‖v‖ ≤ v0 + 2n·(‖r‖ − 0.5) is checked at every tick
//!   of an approach. A start may be above it: the ticks before the deputy
//!   first gets under it are counted apart (`initial_excess_ticks`,
//!   braking); every tick above it after that is a soft breach.

use super::{segment_min_norm, Event, EventKind, World};
use halo_physics::docking::{speed_limit_at, DockingOutcome, DOCK_RADIUS_M};
use serde::{Deserialize, Serialize};

/// One deputy's approach (a docking mission's per-deputy result).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Approach {
    /// `running` while the approach goes on (and at the end if time ran out).
    pub outcome: DockingOutcome,
    /// When it ended, s.
    pub ended_at_s: Option<f64>,
    /// True speed when it reached the port, m/s.
    pub arrival_speed_mps: Option<f64>,
    /// Ticks above the speed limit before it first got under it (braking
    /// from a fast start, not breaches).
    pub initial_excess_ticks: u64,
    /// Largest excess over the speed limit among the breaching ticks, m/s.
    pub max_excess_mps: f64,
    #[serde(skip)]
    pub(super) under_limit_once: bool,
}

impl Approach {
    pub(super) fn start(n_radps: f64, r_m: f64, speed_mps: f64) -> Approach {
        Approach {
            outcome: DockingOutcome::Running,
            ended_at_s: None,
            arrival_speed_mps: None,
            initial_excess_ticks: 0,
            max_excess_mps: 0.0,
            under_limit_once: speed_mps <= speed_limit_at(n_radps, r_m.max(DOCK_RADIUS_M)),
        }
    }

    /// Docked or crashed: the spacecraft is at the port and flies no more.
    pub fn at_port(&self) -> bool {
        matches!(self.outcome, DockingOutcome::Docked | DockingOutcome::Crash)
    }
}

impl World {
    /// Every admitted deputy's approach is over (docking only; `false`
    /// before any deputy flew).
    pub fn docking_over(&self) -> bool {
        !self.deputies.is_empty()
            && self.deputies.values().all(|d| {
                d.approach
                    .is_some_and(|a| a.outcome != DockingOutcome::Running)
            })
    }

    /// End approaches at the port or out of bounds, and check the docking
    /// speed limit, on the true state after a step.
    pub(super) fn check_docking(&mut self) {
        let n = self.n;
        let mut ended = Vec::new();
        for (id, r0) in &self.r_before {
            let Some(d) = self.deputies.get_mut(id) else {
                continue;
            };
            let Some(a) = d.approach.as_mut() else {
                continue;
            };
            let r1 = d.x_hill.fixed_rows::<3>(0).into_owned();
            let m = segment_min_norm(r0, &r1);
            d.min_chief_distance_m = d.min_chief_distance_m.min(m);
            if a.outcome != DockingOutcome::Running {
                continue;
            }
            let speed = d.x_hill.fixed_rows::<3>(3).norm();
            let over = speed - speed_limit_at(n, r1.norm().max(DOCK_RADIUS_M));
            if over > 0.0 {
                if a.under_limit_once {
                    d.breaches.speed_limit += 1;
                    self.breaches.speed_limit += 1;
                    a.max_excess_mps = a.max_excess_mps.max(over);
                } else {
                    a.initial_excess_ticks += 1;
                }
            } else {
                a.under_limit_once = true;
            }
            // At the port if the step came within 0.5 m; out of bounds at the sample.
            let outcome =
                DockingOutcome::judge(n, if m <= DOCK_RADIUS_M { m } else { r1.norm() }, speed);
            if outcome == DockingOutcome::Running {
                continue;
            }
            a.outcome = outcome;
            a.ended_at_s = Some(self.t_s);
            if a.at_port() {
                a.arrival_speed_mps = Some(speed);
                // Attached to (or wrecked on) the chief: at rest where it touched.
                for k in 3..6 {
                    d.x_hill[k] = 0.0;
                }
            }
            if outcome == DockingOutcome::Crash {
                d.breaches.docking_crash += 1;
                self.breaches.docking_crash += 1;
                self.collisions += 1;
            }
            ended.push((*id, outcome, m));
        }
        for (id, outcome, m) in ended {
            let kind = match outcome {
                DockingOutcome::Docked => EventKind::Docked,
                DockingOutcome::Crash => EventKind::DockingCrash,
                _ => EventKind::OutOfBounds,
            };
            self.events.push(Event {
                t_s: self.t_s,
                tick: self.tick,
                kind,
                deputy: id.0,
                other: None,
                distance_m: Some(m),
            });
        }
    }
}
