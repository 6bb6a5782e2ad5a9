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

/// Recomputes the Retrace targets of the sampled steps' episodes, each once
/// from its latest sampled step back to its start (sorts `idx`).
pub(super) fn refresh_sampled(
    memory: &mut Memory<StoredEpisode>,
    idx: &mut [(usize, usize)],
    scale: f64,
    gamma: f64,
    lambda: f64,
) {
    idx.sort_unstable_by(|a, b| b.cmp(a));
    let mut last_e = usize::MAX;
    for &(e, t) in idx.iter() {
        if e != last_e {
            last_e = e;
            memory.episodes[e].refresh(scale, gamma, lambda, t);
        }
    }
}
