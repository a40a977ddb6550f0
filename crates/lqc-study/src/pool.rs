//! Independent jobs side by side on this machine: `workers` threads, each running one job
//! at a time in its own pool of `threads_per_job` threads (so the dense kernels of a job
//! stay on their cores), the results handed to the caller's thread as they finish.
//!
//! Used by `lqc sweep` (and `lqc.sweep` without a Dask client) and by
//! `lqc experiment paper`, whose series are independent runs.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use lqc_io::error::{UserError, UserResult};

/// How many jobs run at once and with how many threads each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Jobs running at the same time.
    pub workers: usize,
    /// Threads of each job's kernels.
    pub threads_per_job: usize,
}

impl Layout {
    /// `workers` jobs side by side sharing `threads` threads (at least one each).
    pub fn side_by_side(threads: usize, workers: usize) -> Self {
        let workers = workers.clamp(1, threads.max(1));
        Self {
            workers,
            threads_per_job: (threads / workers).max(1),
        }
    }

    /// One job at a time with all `threads`.
    pub fn one_at_a_time(threads: usize) -> Self {
        Self {
            workers: 1,
            threads_per_job: threads.max(1),
        }
    }

    /// "2 side by side, 1 thread each" / "one at a time, 2 threads".
    pub fn describe(&self) -> String {
        let t = |n: usize| format!("{n} thread{}", if n == 1 { "" } else { "s" });
        if self.workers == 1 {
            format!("one at a time, {}", t(self.threads_per_job))
        } else {
            format!(
                "{} side by side, {} each",
                self.workers,
                t(self.threads_per_job)
            )
        }
    }
}

/// Run `work(i, &jobs[i])` for every `i` in `order` with `layout`, calling `done(i, result)`
/// on this thread as each finishes (in completion order). `poll` is called on this thread
/// at least every 50 ms; when it returns `false` (or `cancel` is cancelled) no further job
/// starts, and the jobs in flight are awaited (they carry the token themselves). A
/// panicking job is reported as an error after the others finish.
pub fn run<J: Sync, R: Send>(
    jobs: &[J],
    order: &[usize],
    layout: Layout,
    cancel: &lqc::CancelToken,
    work: impl Fn(usize, &J) -> R + Sync,
    mut done: impl FnMut(usize, R),
    mut poll: impl FnMut() -> bool,
) -> UserResult<()> {
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, std::thread::Result<R>)>();
    let mut panicked = None;
    std::thread::scope(|scope| -> UserResult<()> {
        let mut handles = Vec::new();
        for w in 0..layout.workers.min(order.len()) {
            let tx = tx.clone();
            let (next, work, cancel) = (&next, &work, cancel);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(layout.threads_per_job)
                .thread_name(move |t| format!("lqc-job{w}-{t}"))
                .build()
                .map_err(|e| UserError::failure(format!("cannot start a job's threads: {e}")))?;
            handles.push(scope.spawn(move || loop {
                if cancel.is_cancelled() {
                    break;
                }
                let at = next.fetch_add(1, Ordering::SeqCst);
                let Some(&i) = order.get(at) else { break };
                let r = pool.install(|| {
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(i, &jobs[i])))
                });
                if tx.send((i, r)).is_err() {
                    break;
                }
            }));
        }
        drop(tx);
        loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok((i, Ok(r))) => done(i, r),
                Ok((i, Err(_))) => panicked = Some(i),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if !poll() {
                // Stop handing out jobs; the ones running finish or see the interrupt.
                next.store(order.len(), Ordering::SeqCst);
            }
        }
        for h in handles {
            let _ = h.join();
        }
        Ok(())
    })?;
    match panicked {
        Some(i) => Err(UserError::failure(format!(
            "internal error in job {i} (a panic; please report it)"
        ))),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every job runs once, in its own pool of the requested size, and results arrive.
    #[test]
    fn runs_every_job_once_with_the_layout_threads() {
        let jobs: Vec<usize> = (0..20).collect();
        let order: Vec<usize> = (0..20).rev().collect();
        let mut seen = vec![None; 20];
        run(
            &jobs,
            &order,
            Layout::side_by_side(4, 2),
            lqc::CancelToken::never(),
            |i, j| (i * 10 + j, rayon::current_num_threads()),
            |i, r| seen[i] = Some(r),
            || true,
        )
        .unwrap();
        for (i, s) in seen.iter().enumerate() {
            assert_eq!(*s, Some((i * 11, 2)));
        }
    }

    /// `poll` returning false stops new jobs from starting.
    #[test]
    fn a_false_poll_stops_handing_out_jobs() {
        let jobs: Vec<usize> = (0..1000).collect();
        let order: Vec<usize> = (0..1000).collect();
        let mut count = 0;
        run(
            &jobs,
            &order,
            Layout::side_by_side(2, 2),
            lqc::CancelToken::never(),
            |_, _| std::thread::sleep(Duration::from_millis(2)),
            |_, _| count += 1,
            || false,
        )
        .unwrap();
        assert!(count < 1000, "{count} jobs ran after the stop");
    }

    #[test]
    fn layouts_describe_themselves() {
        assert_eq!(
            Layout::side_by_side(2, 2).describe(),
            "2 side by side, 1 thread each"
        );
        assert_eq!(
            Layout::one_at_a_time(2).describe(),
            "one at a time, 2 threads"
        );
        assert_eq!(Layout::side_by_side(2, 8).workers, 2);
    }
}
