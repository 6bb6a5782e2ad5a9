//! One gradient step's batch: the samples copied out of the memory, the
//! gradient of a part of the batch, and the Retrace refresh of the sampled
//! episodes (shared by the sequential and the lockstep schedule).

use super::{sample_loss, SampleIn, SampleOut, StoredEpisode, N_OUTPUTS, OUT_L, OUT_M, OUT_V};
use crate::common::memory::Memory;
use crate::common::net::{Mlp, Tape};
use glider_core::N_FEATURES;

/// A thread's buffers for its part of a batch.
#[derive(Clone, Debug, Default)]
pub(super) struct Worker {
    pub(super) tape: Tape,
    pub(super) x: Vec<f32>,
    pub(super) d_out: Vec<f32>,
    pub(super) grad: Vec<f32>,
    pub(super) out: Vec<SampleOut>,
    pub(super) d_sigma_p: f64,
}

/// What the loss of one sampled step reads of it, copied out of the memory
/// (so that a gradient part reads no memory another thread may write).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Sample {
    /// Standardised observation.
    pub(super) x: [f32; N_FEATURES],
    pub(super) a: f32,
    pub(super) mu_m: f32,
    pub(super) mu_s: f32,
    pub(super) q_ret: f32,
}

/// What every sample's loss reads besides the sample.
#[derive(Clone, Copy, Debug)]
pub(super) struct LossConsts {
    pub(super) c_max: f64,
    pub(super) beta: f64,
    pub(super) sigma_p: f64,
    pub(super) inv_b: f64,
}

/// The (lo, hi) ranges of the batch's parts: `parts` equal chunks, or with
/// `split` (the lockstep schedule) the learner's first `split` samples and
/// the rest.
pub(super) fn part_bounds(b: usize, parts: usize, split: Option<usize>) -> Vec<(usize, usize)> {
    if let Some(s) = split {
        return vec![(0, s), (s, b)];
    }
    let chunk = b.div_ceil(parts.max(1));
    (0..parts)
        .map(|i| ((i * chunk).min(b), ((i + 1) * chunk).min(b)))
        .collect()
}

/// One part of the batch's gradient into `w`: forward, per-sample loss
/// ([`sample_loss`]), backward.
pub(super) fn part_gradient(net: &Mlp, k: LossConsts, w: &mut Worker, part: &[Sample]) {
    w.x.clear();
    for s in part {
        w.x.extend_from_slice(&s.x);
    }
    net.forward(&w.x, part.len(), &mut w.tape);
    let out = w.tape.output();
    w.out.clear();
    w.d_out.clear();
    w.d_sigma_p = 0.0;
    for (i, s) in part.iter().enumerate() {
        let o = &out[i * N_OUTPUTS..(i + 1) * N_OUTPUTS];
        let r = sample_loss(&SampleIn {
            v: o[OUT_V] as f64,
            l: o[OUT_L] as f64,
            m: o[OUT_M] as f64,
            sigma_p: k.sigma_p,
            a: s.a as f64,
            mu_m: s.mu_m as f64,
            mu_s: s.mu_s as f64,
            q_ret: s.q_ret as f64,
            beta: k.beta,
            c_max: k.c_max,
        });
        let mut d = [0.0f32; N_OUTPUTS];
        d[OUT_V] = (r.d_v * k.inv_b) as f32;
        d[OUT_L] = (r.d_l * k.inv_b) as f32;
        d[OUT_M] = (r.d_m * k.inv_b) as f32;
        w.d_out.extend_from_slice(&d);
        w.d_sigma_p += r.d_sigma_p * k.inv_b;
        w.out.push(r);
    }
    w.grad.clear();
    w.grad.resize(net.params.len(), 0.0);
    let d_out = std::mem::take(&mut w.d_out);
    net.backward(&mut w.tape, &d_out, &mut w.grad);
    w.d_out = d_out;
}

/// The batch's gradient split over `pool`'s threads: part `i` (of
/// `bounds`) into `workers[i]` on thread `i`. A panic in a worker is a bug;
/// the pool passes it on.
pub(super) fn pooled_gradient(
    pool: &crate::pool::SpinPool,
    net: &Mlp,
    k: LossConsts,
    workers: &mut [Worker],
    batch: &[Sample],
    bounds: &[(usize, usize)],
) {
    let slots: Vec<std::sync::Mutex<&mut Worker>> =
        workers.iter_mut().map(std::sync::Mutex::new).collect();
    pool.run(&|i| {
        let (lo, hi) = bounds[i];
        let mut w = slots[i].lock().unwrap_or_else(|e| e.into_inner());
        part_gradient(net, k, &mut w, &batch[lo..hi]);
    });
}

/// The sampled steps' episodes, each with its latest sampled step, in
/// memory order (sorts `idx`; every episode index must be in the memory).
fn sampled_episodes<'m>(
    memory: &'m mut Memory<StoredEpisode>,
    idx: &mut [(usize, usize)],
) -> Vec<(&'m mut StoredEpisode, usize)> {
    idx.sort_unstable();
    let mut next = idx.iter().peekable();
    let mut jobs = Vec::with_capacity(idx.len());
    for (e, ep) in memory.episodes.iter_mut().enumerate() {
        let mut latest = None;
        while let Some(&&(_, t)) = next.peek().filter(|s| s.0 == e) {
            latest = Some(t);
            next.next();
        }
        if let Some(t) = latest {
            jobs.push((ep, t));
        }
        if next.peek().is_none() {
            break;
        }
    }
    jobs
}

/// Recomputes the Retrace targets of the sampled steps' episodes, each once
/// from its latest sampled step back to its start (sorts `idx`).
pub(super) fn refresh_sampled(
    memory: &mut Memory<StoredEpisode>,
    idx: &mut [(usize, usize)],
    scale: f64,
    gamma: f64,
    lambda: f64,
) {
    for (ep, t) in sampled_episodes(memory, idx) {
        ep.refresh(scale, gamma, lambda, t);
    }
}

/// [`refresh_sampled`] split over `pool`'s threads: the sampled episodes in
/// contiguous runs of about equal work. An episode's targets depend on that
/// episode alone, so the result is the same bits for any thread count and
/// split (sorts `idx`). A panic in a worker is a bug; the pool passes it on.
pub(super) fn pooled_refresh(
    pool: &crate::pool::SpinPool,
    memory: &mut Memory<StoredEpisode>,
    idx: &mut [(usize, usize)],
    scale: f64,
    gamma: f64,
    lambda: f64,
) {
    let mut jobs = sampled_episodes(memory, idx);
    // Contiguous parts of about equal work (t + 1 steps each).
    let threads = pool.threads();
    let work: usize = jobs.iter().map(|j| j.1 + 1).sum();
    let mut parts: Vec<std::sync::Mutex<&mut [(&mut StoredEpisode, usize)]>> =
        Vec::with_capacity(threads);
    let mut rest: &mut [(&mut StoredEpisode, usize)] = &mut jobs;
    let mut done = 0usize;
    for i in 1..threads {
        let target = work * i / threads;
        let mut n = 0;
        while n < rest.len() && done < target {
            done += rest[n].1 + 1;
            n += 1;
        }
        let (head, tail) = rest.split_at_mut(n);
        parts.push(std::sync::Mutex::new(head));
        rest = tail;
    }
    parts.push(std::sync::Mutex::new(rest));
    pool.run(&|i| {
        let mut part = parts[i].lock().unwrap_or_else(|e| e.into_inner());
        for (ep, t) in part.iter_mut() {
            ep.refresh(scale, gamma, lambda, *t);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A memory of `n` random episodes of 1–60 steps.
    fn memory(n: usize, seed: u64) -> Memory<StoredEpisode> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut m = Memory::default();
        for _ in 0..n {
            let len = rng.gen_range(1..=60);
            let mut v = || {
                (0..len)
                    .map(|_| rng.gen_range(-1.0f32..1.0))
                    .collect::<Vec<_>>()
            };
            let ep = StoredEpisode {
                obs: vec![[0.0; N_FEATURES]; len + 1],
                action: v(),
                mu_m: v(),
                mu_s: v(),
                reward: v(),
                v: v(),
                q: v(),
                rho: v().into_iter().map(|r| r.abs() * 2.0).collect(),
                q_ret: vec![0.0; len],
                terminal: len % 2 == 0,
                v_end: 0.25,
            };
            m.push(ep, usize::MAX);
        }
        m
    }

    #[test]
    fn pooled_refresh_gives_the_one_thread_bits() {
        let base = memory(40, 3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let idx: Vec<(usize, usize)> = (0..64)
            .map(|_| base.locate(rng.gen_range(0..base.total)))
            .collect();
        let mut one = base.clone();
        refresh_sampled(&mut one, &mut idx.clone(), 0.5, 0.99, 1.0);
        // Something was refreshed, and not every episode.
        assert_ne!(one, base);
        let untouched = (0..base.episodes.len()).filter(|e| !idx.iter().any(|s| s.0 == *e));
        for e in untouched {
            assert_eq!(one.episodes[e], base.episodes[e]);
        }
        for threads in [2, 3, 5] {
            let pool = crate::pool::SpinPool::new(threads).unwrap();
            let mut m = base.clone();
            pooled_refresh(&pool, &mut m, &mut idx.clone(), 0.5, 0.99, 1.0);
            for (a, b) in one.episodes.iter().zip(&m.episodes) {
                let bits =
                    |e: &StoredEpisode| e.q_ret.iter().map(|q| q.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(a), bits(b), "{threads} threads");
            }
        }
    }
}
