//! The learner's thread pool, and keeping its helpers awake while an update runs.
//!
//! An update splits its larger products over the threads of a pool (`rayon_core::join`,
//! see `gemm::split`). The thread that trains is itself thread 0 of the pool, so a split
//! costs no hand-off to another thread and allocates nothing. A helper that has gone to
//! sleep between two products is woken through the kernel, which on the virtual machines
//! we measure on costs tens of microseconds, often more than the half product it was
//! woken for; so while an update runs, a helper polls for work instead, and returns when
//! the update does.

use std::sync::atomic::{AtomicBool, Ordering};

/// Threads numeric work on this thread may be split over: those of the learner pool it
/// works in, else 1. (A thread stays registered with its pool's count after the learner
/// that made the pool is dropped; splits then run one after the other, same bits.)
pub fn available() -> usize {
    match rayon_core::current_thread_index() {
        Some(_) => rayon_core::current_num_threads(),
        None => 1,
    }
}

/// Element-wise passes (Adam, soft updates) shorter than this are not split.
const ELEMENTWISE_SPLIT_MIN: usize = 1 << 15;

/// Runs `pass` over `parts` (slices of one length, cut at the same places) split over the
/// available threads. Each element is computed by the same rule whichever thread runs it.
pub fn elementwise<'a, T: Send + Sync, const N: usize>(
    parts: [&'a mut [T]; N],
    shared: &'a [T],
    pass: &(impl Fn([&mut [T]; N], &[T]) + Sync),
) {
    split_elementwise(parts, shared, pass, available());
}

fn split_elementwise<T: Send + Sync, const N: usize>(
    parts: [&mut [T]; N],
    shared: &[T],
    pass: &(impl Fn([&mut [T]; N], &[T]) + Sync),
    ways: usize,
) {
    let len = shared.len();
    if ways < 2 || len < ELEMENTWISE_SPLIT_MIN {
        return pass(parts, shared);
    }
    let mid = len / 2;
    let (shared_a, shared_b) = shared.split_at(mid);
    let mut firsts: [&mut [T]; N] = std::array::from_fn(|_| &mut [][..]);
    let mut seconds: [&mut [T]; N] = std::array::from_fn(|_| &mut [][..]);
    for (i, part) in parts.into_iter().enumerate() {
        let (a, b) = part.split_at_mut(mid);
        firsts[i] = a;
        seconds[i] = b;
    }
    rayon_core::join(
        || split_elementwise(firsts, shared_a, pass, ways / 2),
        || split_elementwise(seconds, shared_b, pass, ways - ways / 2),
    );
}

/// A pool of `threads` threads of which the calling thread is the first.
///
/// A thread can belong to one such pool in its life (rayon keeps the registration when the
/// pool is dropped): a second call on the same thread fails.
pub fn pool_on_this_thread(
    threads: usize,
) -> Result<rayon_core::ThreadPool, rayon_core::ThreadPoolBuildError> {
    rayon_core::ThreadPoolBuilder::new()
        .num_threads(threads)
        .use_current_thread()
        .thread_name(|i| format!("walker-learner-{i}"))
        .build()
}

/// [`pool_on_this_thread`] for more than one thread; None for one (no pool at all).
pub fn pool_for(
    threads: usize,
) -> Result<Option<rayon_core::ThreadPool>, rayon_core::ThreadPoolBuildError> {
    (threads > 1)
        .then(|| pool_on_this_thread(threads))
        .transpose()
}

/// Runs `f` on this thread while another thread of its pool polls for the work `f`
/// splits off. Outside a pool (or in a pool of one) it just runs `f`.
pub fn with_helpers_awake<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let Some(me) = rayon_core::current_thread_index() else {
        return f();
    };
    if rayon_core::current_num_threads() < 2 {
        return f();
    }
    let done = AtomicBool::new(false);
    // Set however `f` ends: a panic in it (or in a half product it split off) is passed on
    // by `join` only once the helper has returned.
    struct Done<'a>(&'a AtomicBool);
    impl Drop for Done<'_> {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Release);
        }
    }
    let (out, ()) = rayon_core::join(
        || {
            let _done = Done(&done);
            f()
        },
        || {
            // Run by this thread itself when no helper took it before `f` ended (or while
            // `f` waits for its own split work): polling here would wait for itself.
            if rayon_core::current_thread_index() == Some(me) {
                return;
            }
            while !done.load(Ordering::Acquire) {
                if rayon_core::yield_now() != Some(rayon_core::Yield::Executed) {
                    // Nothing to steal: let the OS run anything else that waits for a core
                    // (an oversubscribed machine) before looking again.
                    std::thread::yield_now();
                }
            }
        },
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A panic inside an update on a pool of two reaches the caller instead of leaving the
    /// helper polling forever.
    #[test]
    fn a_panic_inside_is_passed_on_not_hung() {
        let outcome = std::thread::spawn(|| {
            let _pool = pool_on_this_thread(2).unwrap();
            let first = with_helpers_awake(|| 41 + 1);
            let second = std::panic::catch_unwind(|| {
                with_helpers_awake(|| -> u32 { panic!("inside the update") })
            });
            (first, second.is_err())
        })
        .join()
        .unwrap();
        assert_eq!(outcome, (42, true));
    }
}
