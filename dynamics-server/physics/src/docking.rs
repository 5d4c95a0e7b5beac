//! The docking task (reference §5): where an approach ends and the speed
//! limit it is flown under. The training environment (`halo-learn`), the
//! world (the truth of a `mission.task = "docking"` run) and the docking
//! policy's observation all use these.

use crate::constants::{MEAN_MOTION_RADPS, SPEED_LIMIT_V0_MPS, SPEED_LIMIT_V1_PER_N};

/// The docking port: an approach ends within this range of the chief, m.
pub const DOCK_RADIUS_M: f64 = 0.5;
/// Speed limit at the port, m/s (v0).
pub const DOCK_V0_MPS: f64 = SPEED_LIMIT_V0_MPS;
/// An approach that drifts beyond this range of the chief is out of bounds, m.
pub const DOCKING_BOUNDS_M: f64 = 1000.0;
/// Start range of a docking approach, m (reference §5: r ~ U[100, 150] m).
pub const DOCKING_START_RANGE_M: (f64, f64) = (100.0, 150.0);
/// Start speed of a docking approach, m/s (reference §5: ‖v‖ ~ U[0, 0.8] m/s).
pub const DOCKING_START_SPEED_MPS: (f64, f64) = (0.0, 0.8);
/// Length of a docking episode, s (reference §5).
pub const DOCKING_HORIZON_S: f64 = 2000.0;

/// The docking speed limit at range `r_m` for mean motion `n_radps`, m/s.
// Reference docking constraint (§5): ‖v‖ ≤ v0 + v1·(‖r‖ − 0.5), v0 = 0.2 m/s, v1 = 2n.
pub fn speed_limit_at(n_radps: f64, r_m: f64) -> f64 {
    DOCK_V0_MPS + SPEED_LIMIT_V1_PER_N * n_radps * (r_m - DOCK_RADIUS_M)
}

/// [`speed_limit_at`] for the reference orbit ([`MEAN_MOTION_RADPS`]).
pub fn speed_limit_mps(r_m: f64) -> f64 {
    speed_limit_at(MEAN_MOTION_RADPS, r_m)
}

/// How a docking approach ends, judged at the port on the true state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DockingOutcome {
    /// Still approaching (or the time ran out first).
    Running,
    /// Reached the port at or under the port's speed limit.
    Docked,
    /// Reached the port faster than its speed limit.
    Crash,
    /// Drifted beyond [`DOCKING_BOUNDS_M`].
    OutOfBounds,
    /// The horizon came first (the training environment's name for a run
    /// that ended still approaching).
    Timeout,
}

impl DockingOutcome {
    /// The outcome at range `r_m` with speed `speed_mps`, for an approach
    /// still running: docked or crashed at the port, out of bounds beyond
    /// them, else still running.
    pub fn judge(n_radps: f64, r_m: f64, speed_mps: f64) -> DockingOutcome {
        if r_m <= DOCK_RADIUS_M {
            if speed_mps <= speed_limit_at(n_radps, DOCK_RADIUS_M) {
                DockingOutcome::Docked
            } else {
                DockingOutcome::Crash
            }
        } else if r_m > DOCKING_BOUNDS_M {
            DockingOutcome::OutOfBounds
        } else {
            DockingOutcome::Running
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            DockingOutcome::Running => "running",
            DockingOutcome::Docked => "docked",
            DockingOutcome::Crash => "crash",
            DockingOutcome::OutOfBounds => "out-of-bounds",
            DockingOutcome::Timeout => "timeout",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limit_is_v0_at_the_port_and_grows_2n_per_metre() {
        assert!((speed_limit_mps(DOCK_RADIUS_M) - 0.2).abs() < 1e-15);
        let dv = speed_limit_mps(100.5) - speed_limit_mps(0.5);
        assert!((dv - 200.0 * MEAN_MOTION_RADPS).abs() < 1e-12, "{dv}");
    }

    #[test]
    fn an_approach_ends_at_the_port_or_beyond_the_bounds() {
        let n = MEAN_MOTION_RADPS;
        assert_eq!(DockingOutcome::judge(n, 0.4, 0.2), DockingOutcome::Docked);
        assert_eq!(
            DockingOutcome::judge(n, 0.5, 0.2000001),
            DockingOutcome::Crash
        );
        assert_eq!(DockingOutcome::judge(n, 0.6, 5.0), DockingOutcome::Running);
        assert_eq!(
            DockingOutcome::judge(n, 1000.1, 0.0),
            DockingOutcome::OutOfBounds
        );
    }
}
