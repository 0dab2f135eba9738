//! Once warm, TD3's, DDPG's and SAC's updates allocate nothing, nor does acting or exploring
//! through the algorithm seam: a counting global allocator watches this thread while they run.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use walker::agent::learner::Learner;
use walker::agent::{AgentConfig, Algo, Preset};
use walker::learn::bench::random_batch;
use walker::learn::ddpg::ddpg;
use walker::learn::td3::td3;
use walker::nn::kernel::{with_kernel, Kernel};
use walker::rng::Pcg64;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static WATCHING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if WATCHING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    WATCHING.with(|w| w.set(true));
    f();
    WATCHING.with(|w| w.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_during(|| {
        let v: Vec<u64> = Vec::with_capacity(10);
        std::hint::black_box(v);
    });
    assert_eq!(n, 1);
}

/// Every algorithm of the table, through the seam the trainer drives: a warm update, a
/// deterministic action and an exploring one allocate nothing.
#[test]
fn every_algorithm_acts_explores_and_updates_without_allocating_once_warm() {
    for algo in Algo::ALL {
        let mut rng = Pcg64::for_purpose(3, 5);
        let config = AgentConfig::preset(algo.info().default_preset, algo);
        let batch = random_batch(config.batch_size, &mut rng);
        let mut learner = Learner::new(&config, &mut rng);
        let obs = [0.1f32; 24];
        for _ in 0..4 {
            learner.update(&batch, &mut rng);
            learner.act(&obs);
            learner.explore(&obs, &mut rng);
        }
        let n = allocations_during(|| {
            for _ in 0..3 {
                std::hint::black_box(learner.update(&batch, &mut rng));
                std::hint::black_box(learner.act(&obs));
                std::hint::black_box(learner.explore(&obs, &mut rng));
                learner.on_episode_start();
            }
        });
        assert_eq!(n, 0, "{algo} allocated {n} times once warm");
    }
}

#[test]
fn warm_td3_and_ddpg_updates_allocate_nothing() {
    for kernel in Kernel::supported() {
        with_kernel(kernel, || warm_updates_allocate_nothing(kernel));
    }
}

fn warm_updates_allocate_nothing(kernel: Kernel) {
    let mut rng = Pcg64::for_purpose(3, 3);
    let batch = random_batch(100, &mut rng);
    let preset = |algo| AgentConfig::preset(Preset::Thesis, algo).learner();
    let mut td3 = td3::<f32>(&preset(Algo::Td3), &mut rng);
    let mut ddpg = ddpg::<f32>(&preset(Algo::Ddpg), &mut rng);
    for _ in 0..4 {
        td3.update(&batch, &mut rng);
        ddpg.update(&batch, &mut rng);
    }
    let n = allocations_during(|| {
        for _ in 0..6 {
            std::hint::black_box(td3.update(&batch, &mut rng));
        }
    });
    assert_eq!(n, 0, "TD3 updates allocated {n} times ({kernel} kernel)");
    let n = allocations_during(|| {
        for _ in 0..3 {
            std::hint::black_box(ddpg.update(&batch, &mut rng));
        }
    });
    assert_eq!(n, 0, "DDPG updates allocated {n} times ({kernel} kernel)");
}

/// With its products split over two threads (the caller leading the pool), a warm update
/// still allocates nothing on the thread that trains.
#[test]
fn warm_threaded_updates_allocate_nothing() {
    std::thread::spawn(|| {
        let mut rng = Pcg64::for_purpose(3, 4);
        let batch = random_batch(100, &mut rng);
        let config = AgentConfig::preset(Preset::Thesis, Algo::Td3);
        let mut learner = Learner::new(&config, &mut rng);
        learner.set_threads(2).unwrap();
        for _ in 0..8 {
            learner.update(&batch, &mut rng);
        }
        let n = allocations_during(|| {
            for _ in 0..6 {
                std::hint::black_box(learner.update(&batch, &mut rng));
            }
        });
        assert_eq!(n, 0, "threaded TD3 updates allocated {n} times");
    })
    .join()
    .unwrap();
}
