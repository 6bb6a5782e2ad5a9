//! The on-policy batch of PPO: the steps of whole episodes flown with the
//! current policy, with generalised advantage estimation (GAE(λ), Schulman
//! et al. 2016) computed once per batch.

use glider_core::N_FEATURES;
use serde::{Deserialize, Serialize};

/// One on-policy step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RolloutStep {
    /// The raw observation s_t.
    pub obs: [f32; N_FEATURES],
    /// The action a_t (before the squash).
    pub action: f32,
    /// log π_old(a_t | s_t).
    pub log_prob: f64,
    /// V_old(s_t).
    pub value: f64,
    /// The scaled reward r_t.
    pub reward: f64,
    /// Advantage estimate Â_t (set by [`Rollout::finish_episode`]).
    pub advantage: f64,
    /// Value target Â_t + V_old(s_t) (set by [`Rollout::finish_episode`]).
    pub ret: f64,
}

/// The steps gathered for one update, episode by episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// All steps, episodes one after another.
    pub steps: Vec<RolloutStep>,
    /// Where the unfinished episode begins in `steps`.
    episode_start: usize,
}

impl Rollout {
    /// Adds one step of the current episode.
    pub fn push(&mut self, step: RolloutStep) {
        self.steps.push(step);
    }

    /// Closes the current episode: GAE(λ) over its steps, backwards, with
    /// δ_t = r_t + γ·V(s_{t+1}) − V(s_t) and Â_t = δ_t + γλ·Â_{t+1}; after
    /// the last step V(s_{t+1}) is `v_end` (0 after a terminal state, V(s_T)
    /// after a truncation).
    pub fn finish_episode(&mut self, v_end: f64, gamma: f64, lambda: f64) {
        gae(&mut self.steps[self.episode_start..], v_end, gamma, lambda);
        self.episode_start = self.steps.len();
    }

    /// Steps held.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether it holds no steps.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Empties the batch (after the update).
    pub fn clear(&mut self) {
        self.steps.clear();
        self.episode_start = 0;
    }
}

/// GAE(λ) of one episode's steps, in place (advantage and return).
pub fn gae(steps: &mut [RolloutStep], v_end: f64, gamma: f64, lambda: f64) {
    let mut next_value = v_end;
    let mut next_adv = 0.0;
    for s in steps.iter_mut().rev() {
        let delta = s.reward + gamma * next_value - s.value;
        next_adv = delta + gamma * lambda * next_adv;
        s.advantage = next_adv;
        s.ret = next_adv + s.value;
        next_value = s.value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(reward: f64, value: f64) -> RolloutStep {
        RolloutStep {
            obs: [0.0; N_FEATURES],
            action: 0.0,
            log_prob: 0.0,
            value,
            reward,
            advantage: f64::NAN,
            ret: f64::NAN,
        }
    }

    #[test]
    fn gae_by_hand_and_its_limits() {
        let mut s = [step(1.0, 0.5), step(2.0, 1.0)];
        gae(&mut s, 0.0, 0.9, 0.8);
        // δ1 = 2 − 1 = 1, Â1 = 1; δ0 = 1 + 0.9·1 − 0.5 = 1.4, Â0 = 1.4 + 0.72·1.
        assert!((s[1].advantage - 1.0).abs() < 1e-12);
        assert!((s[0].advantage - 2.12).abs() < 1e-12);
        assert!((s[0].ret - 2.62).abs() < 1e-12);
        // λ = 1: the discounted return minus V; λ = 0: the one-step δ.
        gae(&mut s, 3.0, 0.9, 1.0);
        assert!((s[0].ret - (1.0 + 0.9 * 2.0 + 0.81 * 3.0)).abs() < 1e-12);
        gae(&mut s, 3.0, 0.9, 0.0);
        assert!((s[0].advantage - (1.0 + 0.9 * 1.0 - 0.5)).abs() < 1e-12);
        // Episodes are closed one by one.
        let mut r = Rollout::default();
        r.push(step(1.0, 0.0));
        r.finish_episode(0.0, 1.0, 1.0);
        r.push(step(5.0, 0.0));
        r.finish_episode(0.0, 1.0, 1.0);
        assert_eq!((r.steps[0].ret, r.steps[1].ret), (1.0, 5.0));
    }
}
