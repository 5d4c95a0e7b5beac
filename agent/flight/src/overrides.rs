//! The operator's overrides: a primary flown instead of the deputy's own
//! controller until released, always through the RTA like any primary.
//!
//! * `hold`: keep the position the override started at;
//! * `goto X Y Z`: fly to a point of Hill's frame and hold it there;
//! * `abort`: retreat radially to [`ABORT_RANGE_M`] from the chief (or stay
//!   as far if already farther) and hold;
//! * `burn DX DY DZ`: deliver a Δv (Hill's frame, m/s) at full thrust per
//!   axis, then coast;
//! * `park` is the RTA's passively safe parking orbit (the flight software
//!   asks the RTA for it; nothing is flown here).
//!
//! Hold and goto are a velocity loop on the Clohessy–Wiltshire model: the
//! desired velocity points at the target (at most [`SPEED_CAP_MPS`], time
//! constant [`POSITION_TAU_S`]), the desired acceleration closes the
//! velocity error in [`VELOCITY_TAU_S`], and the model's own acceleration
//! is cancelled (feedback linearisation).

use halo_proto::command::{OverrideCommand, Refusal};
use nalgebra::Vector3;

/// Closest the speed the loop asks for gets to the RTA's speed limit at
/// the chief (0.2 m/s by default): it flies slowly, and the RTA still has
/// the last word.
pub const SPEED_CAP_MPS: f64 = 0.15;
pub const POSITION_TAU_S: f64 = 60.0;
pub const VELOCITY_TAU_S: f64 = 20.0;
/// Where `abort` retreats to, m from the chief's centre.
pub const ABORT_RANGE_M: f64 = 200.0;
/// Largest point `goto` accepts, m from the chief (the keep-in zone is
/// the RTA's; this only refuses a typo).
pub const GOTO_MAX_M: f64 = 10_000.0;
/// Largest Δv one `burn` may ask for, m/s.
pub const BURN_MAX_MPS: f64 = 5.0;
/// Most waypoints one plan may hold.
pub const PLAN_MAX_WAYPOINTS: usize = 64;
/// A plan's waypoint is reached within its `arrive_m` and below this speed, m/s.
pub const PLAN_ARRIVE_SPEED_MPS: f64 = 0.02;

/// An override being flown.
#[derive(Debug, Clone)]
pub struct Override {
    pub command: OverrideCommand,
    /// The point held (hold, goto, abort).
    target_hill_m: Option<Vector3<f64>>,
    /// Δv still to deliver (burn), m/s.
    burn_left_mps: Vector3<f64>,
    /// A plan's waypoints after the one flown to now, and how close counts as there, m.
    plan: std::collections::VecDeque<[f64; 3]>,
    arrive_m: f64,
}

impl Override {
    /// Start `cmd` from position `r_hill_m`; a point or a Δv out of range,
    /// or not finite, is refused.
    pub fn start(cmd: OverrideCommand, r_hill_m: &Vector3<f64>) -> Result<Self, Refusal> {
        let bad = |what: &str| Refusal::BadOverride {
            reason: what.to_string(),
        };
        let (target, burn) = match cmd {
            OverrideCommand::Hold => (Some(*r_hill_m), Vector3::zeros()),
            OverrideCommand::Park => (None, Vector3::zeros()),
            OverrideCommand::Abort => {
                let range = r_hill_m.norm();
                let dir = if range > 1e-9 {
                    r_hill_m / range
                } else {
                    Vector3::x()
                };
                (Some(dir * range.max(ABORT_RANGE_M)), Vector3::zeros())
            }
            OverrideCommand::Goto { r_hill_m: p } => {
                let p = Vector3::from(p);
                if !p.iter().all(|x| x.is_finite()) || p.norm() > GOTO_MAX_M {
                    return Err(bad(&format!(
                        "goto: the point must be finite and within {GOTO_MAX_M} m of the chief"
                    )));
                }
                (Some(p), Vector3::zeros())
            }
            OverrideCommand::Burn { dv_hill_mps: dv } => {
                let dv = Vector3::from(dv);
                if !dv.iter().all(|x| x.is_finite()) || dv.norm() > BURN_MAX_MPS {
                    return Err(bad(&format!(
                        "burn: the Δv must be finite and at most {BURN_MAX_MPS} m/s"
                    )));
                }
                (None, dv)
            }
        };
        Ok(Self {
            command: cmd,
            target_hill_m: target,
            burn_left_mps: burn,
            plan: Default::default(),
            arrive_m: 0.0,
        })
    }

    /// A manual plan: `goto` each waypoint in turn, the next once within
    /// `arrive_m` of this one and slower than [`PLAN_ARRIVE_SPEED_MPS`];
    /// the last is held. Every waypoint is checked as a `goto` is.
    pub fn plan(
        waypoints: &[[f64; 3]],
        arrive_m: f64,
        r_hill_m: &Vector3<f64>,
    ) -> Result<Self, Refusal> {
        let bad = |what: String| Refusal::BadOverride { reason: what };
        if waypoints.is_empty() || waypoints.len() > PLAN_MAX_WAYPOINTS {
            return Err(bad(format!(
                "plan: 1 to {PLAN_MAX_WAYPOINTS} waypoints, not {}",
                waypoints.len()
            )));
        }
        if !(arrive_m.is_finite() && (0.1..=100.0).contains(&arrive_m)) {
            return Err(bad(format!(
                "plan: arrive_m = {arrive_m} must be in [0.1, 100] m"
            )));
        }
        for w in waypoints {
            Self::start(OverrideCommand::Goto { r_hill_m: *w }, r_hill_m)?;
        }
        let mut o = Self::start(
            OverrideCommand::Goto {
                r_hill_m: waypoints[0],
            },
            r_hill_m,
        )?;
        o.plan = waypoints[1..].iter().copied().collect();
        o.arrive_m = arrive_m;
        Ok(o)
    }

    /// Waypoints of a plan still ahead, after the one flown to now.
    pub fn plan_left(&self) -> usize {
        self.plan.len()
    }

    /// The point held, if any.
    pub fn target(&self) -> Option<Vector3<f64>> {
        self.target_hill_m
    }

    /// Δv still to deliver (a burn), m/s.
    pub fn burn_left_mps(&self) -> Vector3<f64> {
        self.burn_left_mps
    }

    /// This tick's thrust (N, Hill's frame) at state (`r`, `v`), for a
    /// deputy of `mass_kg` with `thrust_max_n` per axis, mean motion `n`,
    /// tick `dt_s`.
    pub fn thrust(
        &mut self,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
        n: f64,
        mass_kg: f64,
        thrust_max_n: f64,
        dt_s: f64,
    ) -> Vector3<f64> {
        let clamp = |u: Vector3<f64>| u.map(|x| x.clamp(-thrust_max_n, thrust_max_n));
        if let Some(p) = self.target_hill_m {
            if (r - p).norm() < self.arrive_m && v.norm() < PLAN_ARRIVE_SPEED_MPS {
                if let Some(next) = self.plan.pop_front() {
                    self.command = OverrideCommand::Goto { r_hill_m: next };
                    self.target_hill_m = Some(Vector3::from(next));
                }
            }
        }
        if let Some(p) = self.target_hill_m {
            let e = r - p;
            let mut v_des = -e / POSITION_TAU_S;
            if v_des.norm() > SPEED_CAP_MPS {
                v_des *= SPEED_CAP_MPS / v_des.norm();
            }
            let a_des = (v_des - v) / VELOCITY_TAU_S;
            // CW natural acceleration: ẍ = 3n²x + 2nẏ, ÿ = −2nẋ, z̈ = −n²z
            // (Clohessy & Wiltshire 1960), cancelled.
            let a_cw = Vector3::new(
                3.0 * n * n * r.x + 2.0 * n * v.y,
                -2.0 * n * v.x,
                -n * n * r.z,
            );
            return clamp((a_des - a_cw) * mass_kg);
        }
        if self.burn_left_mps.norm() > 0.0 {
            // Δv = u·dt/m per axis, at most full thrust each tick.
            let u = clamp(self.burn_left_mps * (mass_kg / dt_s));
            self.burn_left_mps -= u * (dt_s / mass_kg);
            if self.burn_left_mps.norm() < 1e-12 {
                self.burn_left_mps = Vector3::zeros();
            }
            return u;
        }
        Vector3::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_physics::cwh::CwhStep;

    const N: f64 = 0.001027;
    const M: f64 = 12.0;
    const U: f64 = 1.0;

    /// Fly `o` for `ticks` seconds on the exact CW step from (`r`, `v`).
    fn fly(
        o: &mut Override,
        r: Vector3<f64>,
        v: Vector3<f64>,
        ticks: u32,
    ) -> (Vector3<f64>, Vector3<f64>, f64) {
        let step = CwhStep::new(N, 1.0, M);
        let mut x = halo_physics::cwh::state6(&r, &v);
        let mut dv = 0.0;
        for _ in 0..ticks {
            let (r, v) = (
                x.fixed_rows::<3>(0).into_owned(),
                x.fixed_rows::<3>(3).into_owned(),
            );
            let u = o.thrust(&r, &v, N, M, U, 1.0);
            dv += u.abs().sum() / M;
            x = step.step(&x, &u);
        }
        (
            x.fixed_rows::<3>(0).into_owned(),
            x.fixed_rows::<3>(3).into_owned(),
            dv,
        )
    }

    #[test]
    fn a_plan_flies_each_waypoint_in_turn_and_holds_the_last() {
        let r0 = Vector3::new(100.0, 0.0, 0.0);
        let wps = [[100.0, 40.0, 0.0], [60.0, 60.0, 10.0]];
        let mut o = Override::plan(&wps, 2.0, &r0).unwrap();
        assert_eq!(o.target(), Some(Vector3::from(wps[0])));
        assert_eq!(o.plan_left(), 1);
        let (r, v, _) = fly(&mut o, r0, Vector3::zeros(), 6000);
        assert_eq!(o.plan_left(), 0, "the first waypoint was reached");
        assert_eq!(o.command, OverrideCommand::Goto { r_hill_m: wps[1] });
        assert!(
            (r - Vector3::from(wps[1])).norm() < 0.5 && v.norm() < 1e-3,
            "{r:?} {v:?}"
        );
        // Checked as gotos are, and never empty.
        assert!(Override::plan(&[], 2.0, &r0).is_err());
        assert!(Override::plan(&[[f64::NAN, 0.0, 0.0]], 2.0, &r0).is_err());
        assert!(Override::plan(&wps, 0.0, &r0).is_err());
    }

    #[test]
    fn hold_keeps_the_point_it_started_at_against_the_drift() {
        let r0 = Vector3::new(80.0, -30.0, 20.0);
        let mut o = Override::start(OverrideCommand::Hold, &r0).unwrap();
        // Moving at 5 cm/s when the hold starts: it stops and comes back.
        let (r, v, _) = fly(&mut o, r0, Vector3::new(0.05, 0.0, -0.02), 1500);
        assert!((r - r0).norm() < 0.5, "{r:?}");
        assert!(v.norm() < 1e-3, "{v:?}");
    }

    #[test]
    fn goto_flies_to_the_point_no_faster_than_the_cap_and_abort_retreats() {
        let r0 = Vector3::new(100.0, 0.0, 0.0);
        let p = [0.0, 120.0, 30.0];
        let mut o = Override::start(OverrideCommand::Goto { r_hill_m: p }, &r0).unwrap();
        let step = CwhStep::new(N, 1.0, M);
        let mut x = halo_physics::cwh::state6(&r0, &Vector3::zeros());
        let mut top = 0.0f64;
        for _ in 0..4000 {
            let (r, v) = (
                x.fixed_rows::<3>(0).into_owned(),
                x.fixed_rows::<3>(3).into_owned(),
            );
            let u = o.thrust(&r, &v, N, M, U, 1.0);
            x = step.step(&x, &u);
            top = top.max(x.fixed_rows::<3>(3).norm());
        }
        let r = x.fixed_rows::<3>(0).into_owned();
        assert!((r - Vector3::from(p)).norm() < 0.5, "{r:?}");
        assert!(top < SPEED_CAP_MPS * 1.05, "{top}");
        let near = Vector3::new(30.0, 40.0, 0.0);
        let a = Override::start(OverrideCommand::Abort, &near).unwrap();
        let t = a.target().unwrap();
        assert!(
            (t.norm() - ABORT_RANGE_M).abs() < 1e-9
                && (t.normalize() - near.normalize()).norm() < 1e-12
        );
        let far = Vector3::new(300.0, 0.0, 0.0);
        assert_eq!(
            Override::start(OverrideCommand::Abort, &far)
                .unwrap()
                .target(),
            Some(far)
        );
    }

    #[test]
    fn a_burn_delivers_its_delta_v_exactly_then_coasts() {
        let dv = [0.3, -0.05, 0.0];
        let mut o =
            Override::start(OverrideCommand::Burn { dv_hill_mps: dv }, &Vector3::zeros()).unwrap();
        let mut total = Vector3::zeros();
        for _ in 0..10 {
            let u = o.thrust(&Vector3::zeros(), &Vector3::zeros(), N, M, U, 1.0);
            assert!(u.amax() <= U);
            total += u / M;
        }
        // 0.3 m/s at 1/12 m/s² per tick: 4 ticks at full thrust, then the rest.
        assert!((total - Vector3::from(dv)).norm() < 1e-12, "{total:?}");
        assert_eq!(o.burn_left_mps(), Vector3::zeros());
    }

    #[test]
    fn out_of_range_or_not_finite_overrides_are_refused() {
        let r = Vector3::new(50.0, 0.0, 0.0);
        for bad in [
            OverrideCommand::Goto {
                r_hill_m: [f64::NAN, 0.0, 0.0],
            },
            OverrideCommand::Goto {
                r_hill_m: [2e4, 0.0, 0.0],
            },
            OverrideCommand::Burn {
                dv_hill_mps: [6.0, 0.0, 0.0],
            },
            OverrideCommand::Burn {
                dv_hill_mps: [0.0, f64::INFINITY, 0.0],
            },
        ] {
            assert!(matches!(
                Override::start(bad, &r),
                Err(Refusal::BadOverride { .. })
            ));
        }
    }
}
