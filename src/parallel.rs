//! Independent jobs over a list (solved tests, replays of runs), on as many threads as the
//! machine has, each job on a thread of its own from start to end.
//!
//! Plain threads rather than a rayon pool: inside a rayon pool the learner splits its
//! products over the pool's threads (`nn::threads`), so a replayed run would no longer train
//! on one thread as it did when it was made.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// `job` applied to every item, on up to `available_parallelism` threads; the results come
/// back in the items' order, whatever order the jobs finished in.
pub fn map<T: Sync, R: Send>(items: &[T], job: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len());
    if workers <= 1 {
        return items.iter().map(job).collect();
    }
    let results: Vec<Mutex<Option<R>>> = items.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(k) else {
                    break;
                };
                let result = job(item);
                *results[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(result);
            });
        }
    });
    results
        .into_iter()
        .map(|slot| {
            slot.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every job ran: a panicking job ends the scope with its panic")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_the_items_order_whatever_order_jobs_end_in() {
        let items: Vec<u64> = (0..23).collect();
        let out = map(&items, |&i| {
            // Later items finish first.
            std::thread::sleep(std::time::Duration::from_millis(23 - i));
            (i * i, std::thread::current().id())
        });
        let squares: Vec<u64> = out.iter().map(|r| r.0).collect();
        assert_eq!(squares, items.iter().map(|i| i * i).collect::<Vec<_>>());
        if std::thread::available_parallelism().map_or(1, |n| n.get()) > 1 {
            let threads: std::collections::HashSet<_> = out.iter().map(|r| r.1).collect();
            assert!(threads.len() > 1, "the jobs ran on one thread");
        }
    }

    #[test]
    fn no_items_no_jobs() {
        let out: Vec<u8> = map(&[] as &[u8], |_| panic!("no job to run"));
        assert!(out.is_empty());
    }
}
