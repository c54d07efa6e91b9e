//! A fixed team of threads that spin between short parallel passes.
//!
//! A DEM step of a 1 500-particle box takes ~0.1 ms and has three parallel passes (drift, pair evaluation, force
//! scatter). Under rayon each pass is a fork–join whose idle worker, between passes, yields and then sleeps; on
//! this 2-vCPU VM each pass cost a few to ~12 µs of start-up and join (measured outside granflow), and 17 % of a
//! 2-thread shear-box run's samples were in rayon's idle loop (`sched_yield`, `__schedule`, steals; 2026-12-25).
//! A team keeps `threads − 1` workers waiting on an epoch counter, spinning for a while, then yielding, then
//! parked; [`Team::run`] publishes a job, runs part 0 on the caller and waits for the others.
//!
//! [`Team::each`] hands out parts that the caller cut; what a part computes does not depend on the thread that
//! takes it, and callers that need bit-identical results for any thread count make each element's result
//! independent of the cut too (see `dem/world.rs`).
use std::cell::UnsafeCell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::{hint, sync::Arc, thread};

/// Spin-loop iterations a waiting thread spends before it starts yielding (not timed; 8 192 showed no gain in two bench runs).
const SPINS: u32 = 1 << 6;
/// `yield_now` calls after the spins before a worker parks (of the order of a millisecond, not timed: a gap between
/// passes that long is not within a step).
const YIELDS: u32 = 1 << 10;

/// Parts per thread that [`Team::map`] and the DEM passes cut their work into, for [`Team::each`] to balance.
pub const PARTS_PER_THREAD: usize = 4;

type Job = *const (dyn Fn(usize) + Sync);

struct Shared {
    /// Incremented by [`Team::run`] for each job and once more on drop.
    epoch: AtomicU64,
    /// Workers that finished the current job.
    done: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool,
    /// The current job; written by `run` only while every worker waits for the next epoch.
    job: UnsafeCell<Option<Job>>,
}

// SAFETY: `job` is written only by `run` between jobs (all workers have incremented `done` and wait for a new
// epoch, which is published with Release after the write), and read by workers only after they observed that epoch
// with Acquire. The pointee is `Sync`.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// A team of `threads` threads: the caller of [`Team::run`] and `threads − 1` workers owned by the team.
pub struct Team {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    /// Serialises concurrent `run` calls (a team runs one job at a time).
    running: Mutex<()>,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Team({} threads)", self.threads())
    }
}

fn wait(mut ready: impl FnMut() -> bool, park: bool) {
    let mut n = 0u32;
    while !ready() {
        n = n.saturating_add(1);
        if n < SPINS {
            hint::spin_loop();
        } else if !park || n < SPINS + YIELDS {
            thread::yield_now();
        } else {
            // `run` unparks every worker after publishing an epoch, so a wake-up is never lost: a token left by
            // an earlier unpark makes this return at once and the loop tests again.
            thread::park();
        }
    }
}

impl Team {
    /// A team of `threads` (at least 1; 1 spawns no thread and runs every job on the caller).
    pub fn new(threads: usize) -> Self {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            done: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            job: UnsafeCell::new(None),
        });
        let workers = (1..threads.max(1))
            .map(|t| {
                let s = Arc::clone(&shared);
                thread::Builder::new()
                    .name(format!("granflow-team-{t}"))
                    .spawn(move || worker(&s, t))
                    .expect("a team thread starts")
            })
            .collect();
        Self {
            shared,
            workers,
            running: Mutex::new(()),
        }
    }

    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Runs `f(t)` for every `t` in `0..threads()`, `f(0)` on the caller, and returns when all have returned. A
    /// panic in any part is re-raised here after every part has finished. Not re-entrant: `f` must not call `run`
    /// on the same team (concurrent callers from other threads wait for their turn).
    pub fn run<F: Fn(usize) + Sync>(&self, f: F) {
        if self.workers.is_empty() {
            f(0);
            return;
        }
        let _one_at_a_time = self.running.lock().unwrap_or_else(|e| e.into_inner());
        let job: &(dyn Fn(usize) + Sync) = &f;
        // SAFETY: the lifetime of `f` is erased to store it; it outlives every use, since this function does not
        // return (or unwind) before all workers have counted themselves done with it, and they do not read `job`
        // again before the next epoch.
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(job) };
        // SAFETY: every worker is waiting for the next epoch (the previous `run` waited for all of them).
        unsafe { *self.shared.job.get() = Some(job) };
        self.shared.done.store(0, Ordering::Relaxed);
        self.shared.epoch.fetch_add(1, Ordering::Release);
        for w in &self.workers {
            w.thread().unpark();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| f(0)));
        let others = self.workers.len();
        wait(|| self.shared.done.load(Ordering::Acquire) == others, false);
        // Cleared whatever happened on the caller, so that a later job does not report this one's panic.
        let theirs = self.shared.panicked.swap(false, Ordering::Relaxed);
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if theirs {
            panic!("a team thread panicked");
        }
    }

    /// `f(k, part)` for the `k`-th of `parts`, the results in part order. Parts are claimed from both ends of the
    /// list: even threads (the caller among them) take the first remaining part, odd ones the last, until the two
    /// ends meet. A thread that starts late or runs slow thus takes fewer parts, while with two threads each keeps
    /// to its own end of the data from pass to pass (a single shared counter would deal the parts out alternately,
    /// moving their cache lines between the cores; the two were not compared on equal terms). What a part
    /// computes does not depend on which thread takes it.
    pub fn each<T: Send, R: Send>(&self, parts: Vec<T>, f: impl Fn(usize, T) -> R + Sync) -> Vec<R> {
        let n = parts.len();
        assert!(n < u32::MAX as usize, "{n} parts");
        let ins: Vec<Mutex<Option<T>>> = parts.into_iter().map(|p| Mutex::new(Some(p))).collect();
        let outs: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
        // The parts not yet claimed, [lo, hi), packed as lo << 32 | hi.
        let left = AtomicU64::new(n as u64);
        self.run(|t| {
            while let Some(k) = claim(&left, t % 2 == 0) {
                let part = ins[k].lock().expect("claimed once").take().expect("taken once");
                *outs[k].lock().expect("claimed once") = Some(f(k, part));
            }
        });
        outs.into_iter()
            .map(|o| o.into_inner().expect("no poison").expect("every part ran"))
            .collect()
    }

    /// The results of `f(i)` for `i` in `0..n`, in order, computed in runs of consecutive `i` ([`Self::each`]).
    pub fn map<R: Send>(&self, n: usize, f: impl Fn(usize) -> R + Sync) -> Vec<R> {
        let len = n.div_ceil(PARTS_PER_THREAD * self.threads()).max(1);
        let ranges: Vec<std::ops::Range<usize>> = (0..n).step_by(len).map(|lo| lo..(lo + len).min(n)).collect();
        self.each(ranges, |_, r| r.map(&f).collect::<Vec<R>>())
            .into_iter()
            .flatten()
            .collect()
    }
}

/// Takes the first (`front`) or the last of the parts `[lo, hi)` packed in `left`; `None` when none is left.
fn claim(left: &AtomicU64, front: bool) -> Option<usize> {
    let mut cur = left.load(Ordering::Relaxed);
    loop {
        let (lo, hi) = (cur >> 32, cur & 0xffff_ffff);
        if lo >= hi {
            return None;
        }
        let (next, k) = if front {
            ((lo + 1) << 32 | hi, lo)
        } else {
            (lo << 32 | (hi - 1), hi - 1)
        };
        match left.compare_exchange_weak(cur, next, Ordering::Relaxed, Ordering::Relaxed) {
            Ok(_) => return Some(k as usize),
            Err(now) => cur = now,
        }
    }
}

fn worker(s: &Shared, t: usize) {
    let mut seen = 0u64;
    loop {
        wait(|| s.epoch.load(Ordering::Acquire) != seen, true);
        seen = s.epoch.load(Ordering::Acquire);
        if s.stop.load(Ordering::Acquire) {
            return;
        }
        // SAFETY: the epoch was published after the job was stored, and `run` keeps it alive until `done` counts
        // this worker.
        let job = unsafe { (*s.job.get()).expect("a job is published with its epoch") };
        // SAFETY: the pointee is alive until `done` counts this worker (above).
        if catch_unwind(AssertUnwindSafe(|| unsafe { (*job)(t) })).is_err() {
            s.panicked.store(true, Ordering::Relaxed);
        }
        s.done.fetch_add(1, Ordering::Release);
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        self.shared.epoch.fetch_add(1, Ordering::Release);
        for w in self.workers.drain(..) {
            w.thread().unpark();
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_part_runs_once_per_job_and_results_keep_their_order() {
        for threads in 1..=3 {
            let team = Team::new(threads);
            for round in 0..200usize {
                let v = team.map(1000 + round, |i| i * 3 + round);
                assert_eq!(v, (0..1000 + round).map(|i| i * 3 + round).collect::<Vec<_>>());
            }
            let hits: Vec<AtomicUsize> = (0..threads).map(|_| AtomicUsize::new(0)).collect();
            for _ in 0..50 {
                team.run(|t| {
                    hits[t].fetch_add(1, Ordering::Relaxed);
                });
            }
            assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 50));
        }
    }

    #[test]
    fn each_hands_out_mutable_parts() {
        let team = Team::new(2);
        let mut data = vec![1.0f64; 1001];
        let parts: Vec<&mut [f64]> = data.chunks_mut(100).collect();
        let sums = team.each(parts, |k, p| {
            p.iter_mut().for_each(|x| *x += k as f64);
            p.iter().sum::<f64>()
        });
        let expect: Vec<f64> = (0..11)
            .map(|k| if k < 10 { 100.0 * (1 + k) as f64 } else { 11.0 })
            .collect();
        assert_eq!(sums, expect);
        assert_eq!(data[99], 1.0);
        assert_eq!(data[100], 2.0);
        assert_eq!(data[1000], 11.0);
    }

    #[test]
    fn parts_are_claimed_once_from_both_ends() {
        let left = AtomicU64::new(5);
        let got: Vec<Option<usize>> = [true, false, false, true, true, false]
            .iter()
            .map(|&front| claim(&left, front))
            .collect();
        assert_eq!(got, vec![Some(0), Some(4), Some(3), Some(1), Some(2), None]);
    }

    #[test]
    fn a_panicking_part_is_raised_on_the_caller_and_the_team_still_works() {
        let team = Team::new(2);
        let r = catch_unwind(AssertUnwindSafe(|| team.run(|t| assert_ne!(t, 1, "part 1 fails"))));
        assert!(r.is_err());
        assert_eq!(team.map(10, |i| i), (0..10).collect::<Vec<_>>());
        // Both parts failing: the caller's panic is raised, and the worker's is not carried to the next job.
        let r = catch_unwind(AssertUnwindSafe(|| team.run(|_| panic!("every part fails"))));
        assert!(r.is_err());
        team.run(|_| {});
    }

    #[test]
    fn a_parked_worker_wakes_for_the_next_job() {
        let team = Team::new(2);
        team.run(|_| {});
        thread::sleep(std::time::Duration::from_millis(50));
        assert_eq!(team.map(4, |i| i + 1), vec![1, 2, 3, 4]);
    }
}
