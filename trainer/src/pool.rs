//! A fixed set of worker threads that wait for the next job by spinning.
//!
//! Racer splits every gradient step (≈ 0.3–0.6 ms) over its threads.
//! Spawning threads at every step, or waking sleeping pool threads
//! (`rayon`), costs tens of microseconds each time; these workers spin on an
//! atomic counter between jobs instead (yielding the core after a few
//! hundred rounds, and sleeping only after ≈ 1 ms without work, e.g. while
//! the learner evaluates or writes a checkpoint), so a job starts within
//! about a microsecond.
//!
//! Which part of the job a thread does is fixed by its index, so the split,
//! and therefore the result, depends only on the thread count.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The job of one [`SpinPool::run`], its lifetime erased.
#[derive(Clone, Copy)]
struct JobPtr(*const (dyn Fn(usize) + Sync + 'static));

// SAFETY: the pointee is `Sync`, and `SpinPool::run` keeps it alive until
// every worker has finished calling it (see there).
unsafe impl Send for JobPtr {}

struct Shared {
    generation: AtomicU64,
    done: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool,
    job: Mutex<Option<JobPtr>>,
}

/// `n − 1` worker threads; the calling thread is the n-th.
pub struct SpinPool {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
    /// Serialises `run` calls from clones of the owner on different threads.
    running: Mutex<()>,
}

impl std::fmt::Debug for SpinPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpinPool")
            .field("threads", &self.threads())
            .finish()
    }
}

impl SpinPool {
    /// A pool of `threads` (at least 1; 1 means no extra thread).
    ///
    /// # Errors
    /// The OS refused to start a thread.
    pub fn new(threads: usize) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            generation: AtomicU64::new(0),
            done: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            job: Mutex::new(None),
        });
        let mut pool = Self {
            shared,
            handles: Vec::new(),
            running: Mutex::new(()),
        };
        for index in 1..threads.max(1) {
            let shared = pool.shared.clone();
            let h = std::thread::Builder::new()
                .name(format!("racer-{index}"))
                .spawn(move || worker(&shared, index))?;
            pool.handles.push(h);
        }
        Ok(pool)
    }

    /// Threads that take part in a job, the caller's included.
    pub fn threads(&self) -> usize {
        self.handles.len() + 1
    }

    /// Calls `job(i)` once for every `i` in `0..threads()`, `i = 0` on the
    /// calling thread, the others on the workers, and returns when all are
    /// done.
    ///
    /// # Panics
    /// If `job` panics on any thread (a bug in the job), after every call
    /// has ended.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        let _guard = self.running.lock().unwrap_or_else(|e| e.into_inner());
        let n = self.handles.len();
        if n > 0 {
            // SAFETY: only the lifetime is erased. The workers call the job
            // only between the generation bump below and their `done`
            // increment, and this function does not return (nor unwind:
            // the caller's own call is caught) before `done` reaches `n`,
            // so the borrow outlives every use.
            let ptr: *const (dyn Fn(usize) + Sync + '_) = job;
            let ptr: *const (dyn Fn(usize) + Sync + 'static) = unsafe { std::mem::transmute(ptr) };
            *self.shared.job.lock().unwrap_or_else(|e| e.into_inner()) = Some(JobPtr(ptr));
            self.shared.done.store(0, Ordering::Release);
            self.shared.generation.fetch_add(1, Ordering::AcqRel);
        }
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        let mut spins = 0u32;
        while self.shared.done.load(Ordering::Acquire) < n {
            spins = spins.saturating_add(1);
            backoff(spins);
        }
        *self.shared.job.lock().unwrap_or_else(|e| e.into_inner()) = None;
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if self.shared.panicked.swap(false, Ordering::AcqRel) {
            panic!("a worker thread panicked");
        }
    }
}

impl Drop for SpinPool {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

/// Spin first; after a few hundred rounds also offer the core to another
/// thread, so that more threads than cores still make progress.
fn backoff(spins: u32) {
    if spins < 256 {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

fn worker(shared: &Shared, index: usize) {
    let mut seen = 0u64;
    loop {
        let idle_since = Instant::now();
        let mut spins = 0u32;
        loop {
            let g = shared.generation.load(Ordering::Acquire);
            if g != seen {
                seen = g;
                break;
            }
            if shared.stop.load(Ordering::Acquire) {
                return;
            }
            spins = spins.saturating_add(1);
            if spins % 1024 == 0 && idle_since.elapsed() > Duration::from_millis(1) {
                std::thread::sleep(Duration::from_micros(50));
            } else {
                backoff(spins);
            }
        }
        let job = *shared.job.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(JobPtr(ptr)) = job {
            // SAFETY: see `SpinPool::run`: the job is alive until `done`
            // counts this call.
            let f = unsafe { &*ptr };
            if catch_unwind(AssertUnwindSafe(|| f(index))).is_err() {
                shared.panicked.store(true, Ordering::Release);
            }
        }
        shared.done.fetch_add(1, Ordering::AcqRel);
    }
}

/// Runs `work(k, &mut workers[k])` for every worker: on the calling thread
/// for one worker, else on `pool` (created, or re-created for another
/// count, on first use and kept). Each worker computes its part of a batch;
/// the caller sums the parts in worker order, so the result depends on the
/// number of workers only.
///
/// # Errors
/// The pool's threads could not be started.
pub fn for_each_worker<W: Send>(
    pool: &mut Option<Arc<SpinPool>>,
    workers: &mut [W],
    work: &(dyn Fn(usize, &mut W) + Sync),
) -> std::io::Result<()> {
    let n = workers.len();
    if n == 1 {
        work(0, &mut workers[0]);
        return Ok(());
    }
    let p = match pool {
        Some(p) if p.threads() == n => p.clone(),
        _ => {
            let p = Arc::new(SpinPool::new(n)?);
            *pool = Some(p.clone());
            p
        }
    };
    let slots: Vec<Mutex<&mut W>> = workers.iter_mut().map(Mutex::new).collect();
    // A panic in a worker is a bug; `run` passes it on.
    p.run(&|k| {
        let mut w = slots[k].lock().unwrap_or_else(|e| e.into_inner());
        work(k, &mut w);
    });
    Ok(())
}

/// The `k`-th of `parts` contiguous chunks of `0..n` (the first ones one
/// longer where `n` does not divide).
pub fn chunk(n: usize, parts: usize, k: usize) -> std::ops::Range<usize> {
    let size = n.div_ceil(parts.max(1));
    (k * size).min(n)..((k + 1) * size).min(n)
}

/// The CPU's model name (`/proc/cpuinfo`'s first `model name`, "unknown
/// CPU" where there is none), for the benchmarks' reports.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_index_runs_once_per_job() {
        let pool = SpinPool::new(3).expect("threads");
        let hits: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..1000 {
            pool.run(&|i| {
                hits[i].fetch_add(1, Ordering::Relaxed);
            });
        }
        assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1000));
    }

    #[test]
    fn a_panicking_worker_is_reported_and_the_pool_goes_on() {
        let pool = SpinPool::new(2).expect("threads");
        let r = catch_unwind(AssertUnwindSafe(|| pool.run(&|i| assert_ne!(i, 1))));
        assert!(r.is_err());
        let count = AtomicUsize::new(0);
        pool.run(&|_| {
            count.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(count.load(Ordering::Relaxed), 2);
    }
}
