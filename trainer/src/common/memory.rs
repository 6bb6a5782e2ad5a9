//! The episodic replay memory of the off-policy algorithms (Racer, NAF):
//! whole episodes, oldest removed first once more than the memory's size
//! in transitions are held, sampled uniformly by flat step index.

/// The largest replay memory a config may ask for, in transitions (2^24:
/// gigabytes of memory; the paper's is 2^18).
pub const MAX_MEMORY_SIZE: usize = 1 << 24;

use glider_core::N_FEATURES;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What the memory needs to know about a stored episode.
pub trait Stored {
    /// Transitions (actions) in the episode.
    fn len(&self) -> usize;
    /// Whether it has no transitions.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Observations s_0..s_{n−1}, then the final s_n.
    fn observations(&self) -> &[[f32; N_FEATURES]];
    /// Unscaled rewards r_0..r_{n−1}.
    fn rewards(&self) -> &[f32];
}

/// Episodic replay memory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Memory<E> {
    /// Episodes, oldest first.
    pub episodes: VecDeque<E>,
    /// Transitions held.
    pub total: usize,
    /// Start offset of each episode in the flat index.
    #[serde(skip)]
    starts: Vec<usize>,
}

impl<E> Default for Memory<E> {
    fn default() -> Self {
        Self {
            episodes: VecDeque::new(),
            total: 0,
            starts: Vec::new(),
        }
    }
}

impl<E: Stored> Memory<E> {
    /// Stores `episode`, then removes the oldest episodes while more than
    /// `size` transitions are held (never the newest).
    pub fn push(&mut self, episode: E, size: usize) {
        self.total += episode.len();
        self.episodes.push_back(episode);
        while self.total > size && self.episodes.len() > 1 {
            if let Some(old) = self.episodes.pop_front() {
                self.total -= old.len();
            }
        }
        self.reindex();
    }

    /// Rebuilds the flat index (after a push, or a checkpoint load).
    pub fn reindex(&mut self) {
        self.starts.clear();
        let mut s = 0;
        for e in &self.episodes {
            self.starts.push(s);
            s += e.len();
        }
        self.total = s;
    }

    /// Whether a warm-up of `warmup` transitions is over, for a memory of
    /// `size` transitions after a run of `env_steps` environment steps: the
    /// memory holds `warmup` transitions, or the run has flown `size` steps.
    /// The second arm is for a memory no longer than the warm-up plus an
    /// episode (e.g. `size = warmup`): its first eviction leaves it below
    /// `warmup`, and it might never hold exactly that many again. Where the
    /// memory is longer, the first arm fires first.
    pub fn warmed_up(&self, warmup: usize, size: usize, env_steps: u64) -> bool {
        self.total >= warmup || env_steps >= size as u64
    }

    /// Episode and step of flat index `i` (< [`Memory::total`]).
    pub fn locate(&self, i: usize) -> (usize, usize) {
        let e = self.starts.partition_point(|&s| s <= i) - 1;
        (e, i - self.starts[e])
    }

    /// Every stored observation, the final ones included.
    pub fn observations(&self) -> impl Iterator<Item = &[f32; N_FEATURES]> {
        self.episodes.iter().flat_map(|e| e.observations().iter())
    }

    /// The reward scale 1/√(mean r²) over the memory
    /// ([`crate::common::standardize::reward_scale`]).
    pub fn reward_scale(&self) -> f64 {
        crate::common::standardize::reward_scale(
            self.episodes.iter().flat_map(|e| e.rewards().iter()),
            self.total,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Debug, PartialEq)]
    struct Ep(usize, Vec<[f32; N_FEATURES]>, Vec<f32>);
    impl Stored for Ep {
        fn len(&self) -> usize {
            self.0
        }
        fn observations(&self) -> &[[f32; N_FEATURES]] {
            &self.1
        }
        fn rewards(&self) -> &[f32] {
            &self.2
        }
    }

    #[test]
    fn oldest_episodes_go_first_and_the_index_locates_steps() {
        let ep = |n| Ep(n, vec![[0.0; N_FEATURES]; n + 1], vec![1.0; n]);
        let mut m = Memory::default();
        m.push(ep(3), 10);
        m.push(ep(4), 10);
        assert_eq!(m.total, 7);
        assert_eq!(m.locate(0), (0, 0));
        assert_eq!(m.locate(3), (1, 0));
        assert_eq!(m.locate(6), (1, 3));
        m.push(ep(5), 10);
        // 12 > 10: the first episode goes.
        assert_eq!((m.total, m.episodes.len()), (9, 2));
        assert_eq!(m.locate(4), (1, 0));
        // The newest stays even if it alone is larger.
        m.push(ep(20), 10);
        assert_eq!((m.total, m.episodes.len()), (20, 1));
        assert_eq!(m.observations().count(), 21);
        assert_eq!(m.reward_scale(), 1.0);
    }

    #[test]
    fn a_memory_as_long_as_the_warmup_is_warmed_up_once_it_turned_over() {
        let ep = |n| Ep(n, vec![[0.0; N_FEATURES]; n + 1], vec![1.0; n]);
        let mut m = Memory::default();
        m.push(ep(6), 10);
        assert!(!m.warmed_up(10, 10, 6));
        // 6 + 6 > 10: the first episode goes, 6 < 10 are left.
        m.push(ep(6), 10);
        assert_eq!(m.total, 6);
        assert!(m.warmed_up(10, 10, 12));
        // A longer memory: the transitions held decide.
        let mut m = Memory::default();
        m.push(ep(6), 20);
        m.push(ep(6), 20);
        assert!(m.warmed_up(10, 20, 12) && !m.warmed_up(13, 20, 12));
    }
}
