//! A team of threads that run one short job together, again and again: the
//! calling thread and `n − 1` workers that spin for a while between jobs
//! before they sleep.
//!
//! Why not a rayon pool: a vector environment's step is a job of about a
//! millisecond, called hundreds of times a second with a few microseconds of
//! Python between calls. A rayon worker goes to sleep within microseconds of
//! running out of work, and waking it takes about 50 µs on this machine's
//! virtual cores (measured: two sub-environments on two threads stepped no
//! faster than on one, as the caller had run both before the worker woke).
//! Spinning for [`SPIN`] between jobs, as OpenMP's active wait policy does,
//! keeps a worker awake across the Python part of a training loop and bounds
//! what it burns when the caller goes away to do something else.

use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle worker spins before it sleeps.
const SPIN: Duration = Duration::from_micros(300);

/// The job of the current round: a borrowed closure, its lifetime erased.
/// Only dereferenced between the round's start and its end, while the
/// caller of [`Team::run`] waits and the closure it lent is alive.
#[derive(Clone, Copy)]
struct JobRef(*const (dyn Fn(usize) + Sync + 'static));

// SAFETY: the closure behind the pointer is `Sync`, so calling it from any
// thread is sound while it lives (see `JobRef`).
unsafe impl Send for JobRef {}

struct Shared {
    /// Rounds started; a worker runs a round when this passes the last it ran.
    round: AtomicU64,
    job: Mutex<Option<JobRef>>,
    /// Workers yet to finish the current round.
    running: AtomicUsize,
    stop: AtomicBool,
    /// A worker's panic in the current round, for the caller to resume.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// Where sleeping workers wait for the next round.
    sleep: Mutex<()>,
    wake: Condvar,
}

/// The calling thread and `size − 1` workers.
pub(crate) struct Team {
    size: usize,
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl Team {
    /// A team of `size` ≥ 1 threads, the caller's among them.
    pub(crate) fn new(size: usize) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            round: AtomicU64::new(0),
            job: Mutex::new(None),
            running: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panic: Mutex::new(None),
            sleep: Mutex::new(()),
            wake: Condvar::new(),
        });
        let mut team = Self {
            size,
            shared,
            workers: Vec::with_capacity(size.saturating_sub(1)),
        };
        for index in 1..size {
            let shared = team.shared.clone();
            let handle = std::thread::Builder::new()
                .name(format!("garcia-twin-env-{index}"))
                .spawn(move || worker(&shared, index))?;
            // On an error the workers started so far are stopped by `Drop`.
            team.workers.push(handle);
        }
        Ok(team)
    }

    /// Threads in the team.
    pub(crate) fn size(&self) -> usize {
        self.size
    }

    /// Run `job(i)` on every member i at once (0 is the caller) and return
    /// when all have finished; a panic in any member is resumed here, after
    /// all have finished.
    pub(crate) fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        if self.workers.is_empty() {
            job(0);
            return;
        }
        let sh = &*self.shared;
        // SAFETY: the pointer is only used by the workers of this round, and
        // this function does not return (nor unwind) before every one of
        // them has finished with it (`running` back to 0, below).
        let erased: JobRef = JobRef(unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const (dyn Fn(usize) + Sync + 'static),
            >(job as *const _)
        });
        *lock(&sh.job) = Some(erased);
        sh.running.store(self.workers.len(), Ordering::Release);
        sh.round.fetch_add(1, Ordering::AcqRel);
        {
            // Under the lock, so that a worker about to sleep sees the round.
            let _g = lock(&sh.sleep);
            sh.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        // Every worker finishes its round (a panic is caught), so this ends.
        let mut spins = 0u32;
        while sh.running.load(Ordering::Acquire) != 0 {
            spins = spins.saturating_add(1);
            if spins < 1 << 12 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        *lock(&sh.job) = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if let Some(p) = lock(&sh.panic).take() {
            resume_unwind(p);
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        {
            let _g = lock(&self.shared.sleep);
            self.shared.wake.notify_all();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// A lock that a panic elsewhere did not make unusable (the data behind it
/// is a plain slot, valid whatever the panic interrupted).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn worker(sh: &Shared, index: usize) {
    let mut done = 0u64;
    loop {
        // Spin for the next round, then sleep until it comes.
        let since = Instant::now();
        let round = loop {
            let r = sh.round.load(Ordering::Acquire);
            if r != done {
                break r;
            }
            if sh.stop.load(Ordering::Acquire) {
                return;
            }
            if since.elapsed() < SPIN {
                std::hint::spin_loop();
                continue;
            }
            let mut g = lock(&sh.sleep);
            while sh.round.load(Ordering::Acquire) == done && !sh.stop.load(Ordering::Acquire) {
                g = sh.wake.wait(g).unwrap_or_else(|e| e.into_inner());
            }
        };
        done = round;
        let job = *lock(&sh.job);
        if let Some(JobRef(f)) = job {
            // SAFETY: see `Team::run`: the caller waits for this round's end.
            let f = unsafe { &*f };
            if let Err(p) = catch_unwind(AssertUnwindSafe(|| f(index))) {
                lock(&sh.panic).get_or_insert(p);
            }
        }
        sh.running.fetch_sub(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_member_runs_every_round_once() {
        let team = Team::new(3).unwrap();
        let counts: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        for round in 0..2000 {
            // Some rounds after a pause longer than the spin: the sleep path.
            if round % 500 == 0 {
                std::thread::sleep(SPIN * 3);
            }
            team.run(&|i| {
                counts[i].fetch_add(1, Ordering::Relaxed);
            });
        }
        for c in &counts {
            assert_eq!(c.load(Ordering::Relaxed), 2000);
        }
    }

    #[test]
    fn a_worker_panic_reaches_the_caller_and_the_team_goes_on() {
        let team = Team::new(2).unwrap();
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.run(&|i| {
                if i == 1 {
                    panic!("worker one");
                }
            })
        }));
        let msg = r.unwrap_err();
        assert_eq!(msg.downcast_ref::<&str>(), Some(&"worker one"));
        let ran = AtomicUsize::new(0);
        team.run(&|_| {
            ran.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(ran.load(Ordering::Relaxed), 2);
    }
}
