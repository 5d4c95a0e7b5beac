//! The multi-agent inspection task (`inspection-multi`).

use super::*;

/// The multi-agent inspection task (`inspection-multi`, reference §5):
/// K deputies (3 by default) around one chief share coverage of its
/// points. Every deputy is an [`InspectionEnv`] with the same chief and
/// sun; after each step the union of what they have seen is shared with
/// all. A deputy's reward is its own reference reward: +0.01 per point it
/// saw that nobody had seen before this step (two deputies that see a
/// point in the same step both count it), −Δv. Everyone gets +1 when the
/// fleet reaches the success count. A crash, leaving the bounds, or two
/// deputies closer than `collision_m` ends the episode for all, with −1
/// for those involved.
#[derive(Debug)]
pub struct MultiInspectionEnv {
    agents: Vec<InspectionEnv>,
    union: Seen,
    pub collision_m: f64,
}

impl MultiInspectionEnv {
    pub fn new(cfg: InspectionConfig, deputies: usize) -> Self {
        let agents: Vec<InspectionEnv> = (0..deputies.max(1))
            .map(|_| InspectionEnv::new(cfg.clone()))
            .collect();
        Self {
            union: Seen::new(INSPECTION_POINTS),
            agents,
            collision_m: COLLISION_DISTANCE_M,
        }
    }

    pub fn agents(&self) -> &[InspectionEnv] {
        &self.agents
    }

    /// Points the fleet has seen.
    pub fn points_seen(&self) -> usize {
        self.union.count()
    }

    fn share(&mut self) {
        for a in &self.agents {
            self.union.merge(a.seen());
        }
        for a in self.agents.iter_mut() {
            a.share_seen(&self.union);
        }
    }

    /// Start an episode: each deputy at its own random start, one common
    /// sun angle; the same seed gives the same episode.
    pub fn reset(&mut self, seed: u64) -> Vec<[f64; OBS_LEN]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sun: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let k = self.agents.len() as u64;
        for (i, a) in self.agents.iter_mut().enumerate() {
            a.reset(seed.wrapping_mul(k + 1).wrapping_add(i as u64 + 1));
            let x = *a.state();
            a.reset_to(x, sun);
        }
        self.union.clear();
        self.share();
        self.agents.iter().map(|a| a.observe()).collect()
    }

    /// Start from given deputy states and sun angle (known trajectories).
    pub fn reset_to(&mut self, xs: &[State6], sun_theta0_rad: f64) -> Vec<[f64; OBS_LEN]> {
        for (a, x) in self.agents.iter_mut().zip(xs) {
            a.reset_to(*x, sun_theta0_rad);
        }
        self.union.clear();
        self.share();
        self.agents.iter().map(|a| a.observe()).collect()
    }

    /// Step every deputy with its action (missing actions coast).
    pub fn step(&mut self, actions: &[Action]) -> (Vec<[f64; OBS_LEN]>, Vec<StepInfo>) {
        let coast = Action::Discrete(13);
        let mut infos: Vec<StepInfo> = self
            .agents
            .iter_mut()
            .enumerate()
            .map(|(i, a)| a.step(*actions.get(i).unwrap_or(&coast)).1)
            .collect();
        self.share();
        let n = self.agents.len();
        let mut hit = vec![false; n];
        for i in 0..n {
            for j in i + 1..n {
                let d = (self.agents[i].state() - self.agents[j].state())
                    .fixed_rows::<3>(0)
                    .norm();
                if d < self.collision_m {
                    hit[i] = true;
                    hit[j] = true;
                }
            }
        }
        let success = self.points_seen() >= self.agents[0].config().success_points;
        let ended = success || hit.iter().any(|h| *h) || infos.iter().any(|f| f.terminated);
        for (k, f) in infos.iter_mut().enumerate() {
            if hit[k] && f.outcome != Outcome::Crash {
                f.reward -= 1.0;
                f.outcome = Outcome::Crash;
            }
            if success && f.outcome != Outcome::Success && f.outcome != Outcome::Crash {
                f.reward += 1.0;
                f.outcome = Outcome::Success;
            }
            f.points_seen = self.points_seen() as u32;
            if ended {
                f.terminated = true;
                f.truncated = false;
            }
        }
        (self.agents.iter().map(|a| a.observe()).collect(), infos)
    }
}
