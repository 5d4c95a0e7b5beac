//! A vectorised inspection environment.

use super::*;

/// Many environments stepped together; a finished one is reset with the
/// next seed of its stream (seed = base + k·copies + index), and the
/// returned observation is the new episode's first.
#[derive(Debug)]
pub struct VecEnv {
    envs: Vec<InspectionEnv>,
    base_seed: u64,
    episodes: Vec<u64>,
}

impl VecEnv {
    pub fn new(cfg: InspectionConfig, copies: usize, base_seed: u64) -> Self {
        Self {
            envs: (0..copies)
                .map(|_| InspectionEnv::new(cfg.clone()))
                .collect(),
            base_seed,
            episodes: vec![0; copies],
        }
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    fn seed(&self, i: usize) -> u64 {
        self.base_seed
            .wrapping_add(self.episodes[i].wrapping_mul(self.envs.len() as u64))
            .wrapping_add(i as u64)
    }

    /// Reset every copy; observations into `obs` (copies × OBS_LEN).
    pub fn reset(&mut self, obs: &mut Vec<[f64; OBS_LEN]>) {
        obs.clear();
        for i in 0..self.envs.len() {
            self.episodes[i] = 0;
            let s = self.seed(i);
            obs.push(self.envs[i].reset(s));
        }
    }

    /// Step every copy with its action; observations and infos into the
    /// reused buffers.
    pub fn step(
        &mut self,
        actions: &[Action],
        obs: &mut Vec<[f64; OBS_LEN]>,
        infos: &mut Vec<StepInfo>,
    ) {
        obs.clear();
        infos.clear();
        for (i, a) in actions.iter().enumerate().take(self.envs.len()) {
            let (o, info) = self.envs[i].step(*a);
            infos.push(info);
            if info.terminated || info.truncated {
                self.episodes[i] += 1;
                let s = self.seed(i);
                obs.push(self.envs[i].reset(s));
            } else {
                obs.push(o);
            }
        }
    }
}
