//! The replay buffer: a preallocated ring of transitions, sampled uniformly without
//! replacement (`random.sample`, as both listings do) into a reused batch.

use rand::Rng;

use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::learn::Batch;
use crate::rng::Pcg64;

/// Borrowed columns of the filled part: obs, actions, rewards, next_obs, dones.
pub type Stored<'a> = (&'a [f32], &'a [f32], &'a [f32], &'a [f32], &'a [f32]);

/// Why a replay buffer cannot be made or restored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    #[error("a replay buffer needs room for at least one transition")]
    Empty,
    #[error("a replay buffer of {capacity} transitions needs {bytes} bytes, more than this machine's {memory} bytes of memory")]
    TooLarge {
        capacity: usize,
        bytes: u128,
        memory: u128,
    },
    #[error("a replay buffer of {capacity} transitions ({bytes} bytes) cannot be allocated")]
    Unallocatable { capacity: usize, bytes: u128 },
    #[error("{len} transitions with cursor {cursor} do not fit a buffer of capacity {capacity}")]
    Inconsistent {
        len: usize,
        cursor: usize,
        capacity: usize,
    },
    #[error("its tensors disagree in length ({len} rewards)")]
    Lengths { len: usize },
    #[error("tensor '{tensor}' holds a non-finite value at transition {index}")]
    NotFinite { tensor: &'static str, index: usize },
    #[error("tensor 'dones' holds {value} at transition {index}, not 0 or 1")]
    BadDone { index: usize, value: f32 },
}

/// Bytes one stored transition takes: obs, action, reward, next obs, done, as f32.
pub const BYTES_PER_TRANSITION: usize = (2 * OBS_DIM + ACT_DIM + 2) * std::mem::size_of::<f32>();

/// This machine's physical memory in bytes (`MemTotal`), where the OS says.
fn physical_memory() -> Option<u128> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

pub struct Replay {
    capacity: usize,
    len: usize,
    /// Where the next transition goes.
    cursor: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    dones: Vec<f32>,
    picked: Vec<usize>,
}

impl Replay {
    /// Allocates all `capacity` slots now (the OS maps the pages when they are first
    /// written). A buffer larger than the machine's memory, or one the allocator refuses,
    /// is an error, not an abort.
    pub fn new(capacity: usize) -> Result<Replay, ReplayError> {
        Replay::check_size(capacity)?;
        Ok(Replay {
            capacity,
            len: 0,
            cursor: 0,
            obs: vec![0.0; capacity * OBS_DIM],
            actions: vec![0.0; capacity * ACT_DIM],
            rewards: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * OBS_DIM],
            dones: vec![0.0; capacity],
            picked: Vec::new(),
        })
    }

    /// Whether a buffer of `capacity` transitions can be made here: not empty, within the
    /// machine's memory, and granted by the allocator.
    pub fn check_size(capacity: usize) -> Result<(), ReplayError> {
        if capacity == 0 {
            return Err(ReplayError::Empty);
        }
        let bytes = capacity as u128 * BYTES_PER_TRANSITION as u128;
        if let Some(memory) = physical_memory().filter(|&m| bytes > m) {
            return Err(ReplayError::TooLarge {
                capacity,
                bytes,
                memory,
            });
        }
        // Ask the allocator for the whole buffer once before committing to it.
        let mut probe: Vec<u8> = Vec::new();
        let unallocatable = ReplayError::Unallocatable { capacity, bytes };
        let total = usize::try_from(bytes).map_err(|_| unallocatable.clone())?;
        probe.try_reserve_exact(total).map_err(|_| unallocatable)
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn cursor(&self) -> usize {
        self.cursor
    }

    /// Adds a transition, overwriting the oldest once full (a `deque(maxlen=...)`).
    pub fn push(
        &mut self,
        obs: &[f32; OBS_DIM],
        action: &[f32; ACT_DIM],
        reward: f32,
        next_obs: &[f32; OBS_DIM],
        done: bool,
    ) {
        let i = self.cursor;
        self.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(obs);
        self.actions[i * ACT_DIM..(i + 1) * ACT_DIM].copy_from_slice(action);
        self.rewards[i] = reward;
        self.next_obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(next_obs);
        self.dones[i] = if done { 1.0 } else { 0.0 };
        self.cursor = (self.cursor + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Fills `batch` with `batch.len()` distinct transitions chosen uniformly.
    ///
    /// # Panics
    /// When the buffer holds fewer transitions than the batch needs.
    pub fn sample_into(&mut self, batch: &mut Batch<f32>, rng: &mut Pcg64) {
        let k = batch.len();
        assert!(
            self.len >= k,
            "sampling {k} transitions from a buffer of {}",
            self.len
        );
        self.picked.clear();
        self.picked.reserve(k);
        while self.picked.len() < k {
            let i = rng.random_range(0..self.len);
            if !self.picked.contains(&i) {
                self.picked.push(i);
            }
        }
        for (row, &i) in self.picked.iter().enumerate() {
            batch
                .obs
                .row_mut(row)
                .as_slice_mut()
                .expect("row-major")
                .copy_from_slice(&self.obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
            batch
                .actions
                .row_mut(row)
                .as_slice_mut()
                .expect("row-major")
                .copy_from_slice(&self.actions[i * ACT_DIM..(i + 1) * ACT_DIM]);
            batch.rewards[(row, 0)] = self.rewards[i];
            batch
                .next_obs
                .row_mut(row)
                .as_slice_mut()
                .expect("row-major")
                .copy_from_slice(&self.next_obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
            batch.dones[(row, 0)] = self.dones[i];
        }
    }

    /// The stored part, in slot order: (obs, actions, rewards, next_obs, dones).
    pub fn stored(&self) -> Stored<'_> {
        let n = self.len;
        (
            &self.obs[..n * OBS_DIM],
            &self.actions[..n * ACT_DIM],
            &self.rewards[..n],
            &self.next_obs[..n * OBS_DIM],
            &self.dones[..n],
        )
    }

    /// Rebuilds a buffer from [`Replay::stored`] data, validated as a whole: lengths that
    /// agree, finite values, done flags of 0 or 1.
    pub fn restore(
        capacity: usize,
        cursor: usize,
        parts: [Vec<f32>; 5],
    ) -> Result<Replay, ReplayError> {
        let [obs, actions, rewards, next_obs, dones] = parts;
        let len = rewards.len();
        if len > capacity
            || cursor >= capacity.max(1)
            || (len < capacity && cursor != len % capacity)
        {
            return Err(ReplayError::Inconsistent {
                len,
                cursor,
                capacity,
            });
        }
        if obs.len() != len * OBS_DIM
            || next_obs.len() != len * OBS_DIM
            || actions.len() != len * ACT_DIM
            || dones.len() != len
        {
            return Err(ReplayError::Lengths { len });
        }
        for (tensor, values, width) in [
            ("obs", &obs, OBS_DIM),
            ("actions", &actions, ACT_DIM),
            ("rewards", &rewards, 1),
            ("next_obs", &next_obs, OBS_DIM),
        ] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(ReplayError::NotFinite {
                    tensor,
                    index: i / width,
                });
            }
        }
        if let Some(index) = dones.iter().position(|&d| d != 0.0 && d != 1.0) {
            return Err(ReplayError::BadDone {
                index,
                value: dones[index],
            });
        }
        let mut replay = Replay::new(capacity)?;
        replay.obs[..obs.len()].copy_from_slice(&obs);
        replay.actions[..actions.len()].copy_from_slice(&actions);
        replay.rewards[..len].copy_from_slice(&rewards);
        replay.next_obs[..next_obs.len()].copy_from_slice(&next_obs);
        replay.dones[..len].copy_from_slice(&dones);
        replay.len = len;
        replay.cursor = cursor;
        Ok(replay)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transition(v: f32) -> ([f32; OBS_DIM], [f32; ACT_DIM]) {
        ([v; OBS_DIM], [v; ACT_DIM])
    }

    #[test]
    fn ring_overwrites_the_oldest_and_samples_distinct_rows() {
        let mut r = Replay::new(5).unwrap();
        for k in 0..7 {
            let (o, a) = transition(k as f32);
            r.push(&o, &a, k as f32, &o, k % 2 == 0);
        }
        assert_eq!(r.len(), 5);
        assert_eq!(r.cursor(), 2);
        let (_, _, rewards, _, dones) = r.stored();
        assert_eq!(rewards, &[5.0, 6.0, 2.0, 3.0, 4.0]);
        assert_eq!(dones, &[0.0, 1.0, 1.0, 0.0, 1.0]);
        let mut batch = Batch::zeros(5, OBS_DIM, ACT_DIM);
        let mut rng = Pcg64::for_purpose(1, 1);
        r.sample_into(&mut batch, &mut rng);
        let mut seen: Vec<f32> = batch.rewards.iter().copied().collect();
        seen.sort_by(f32::total_cmp);
        assert_eq!(seen, vec![2.0, 3.0, 4.0, 5.0, 6.0], "without replacement");
        for row in 0..5 {
            assert_eq!(batch.obs[(row, 3)], batch.rewards[(row, 0)]);
            assert_eq!(batch.actions[(row, 1)], batch.rewards[(row, 0)]);
        }
    }

    #[test]
    fn sampling_is_uniform_and_restore_round_trips() {
        let mut r = Replay::new(50).unwrap();
        for k in 0..50 {
            let (o, a) = transition(k as f32);
            r.push(&o, &a, k as f32, &o, false);
        }
        let mut counts = [0usize; 50];
        let mut batch = Batch::zeros(10, OBS_DIM, ACT_DIM);
        let mut rng = Pcg64::for_purpose(2, 2);
        for _ in 0..2000 {
            r.sample_into(&mut batch, &mut rng);
            for &v in batch.rewards.iter() {
                counts[v as usize] += 1;
            }
        }
        // 20,000 draws over 50 slots: 400 expected each, sd 20.
        assert!(
            counts.iter().all(|&c| (300..500).contains(&c)),
            "{counts:?}"
        );
        let (o, a, rw, n, d) = r.stored();
        let back = Replay::restore(
            50,
            r.cursor(),
            [o.to_vec(), a.to_vec(), rw.to_vec(), n.to_vec(), d.to_vec()],
        )
        .unwrap();
        assert_eq!(back.stored(), r.stored());
        assert!(matches!(
            Replay::restore(
                10,
                0,
                [o.to_vec(), a.to_vec(), rw.to_vec(), n.to_vec(), d.to_vec()]
            ),
            Err(ReplayError::Inconsistent { .. })
        ));
        let parts = |f: &dyn Fn(&mut [Vec<f32>; 5])| {
            let mut p = [o.to_vec(), a.to_vec(), rw.to_vec(), n.to_vec(), d.to_vec()];
            f(&mut p);
            Replay::restore(50, r.cursor(), p)
        };
        assert_eq!(
            parts(&|p| p[3][24 * 7 + 2] = f32::NAN).err(),
            Some(ReplayError::NotFinite {
                tensor: "next_obs",
                index: 7
            })
        );
        assert_eq!(
            parts(&|p| p[1][9] = f32::INFINITY).err(),
            Some(ReplayError::NotFinite {
                tensor: "actions",
                index: 2
            })
        );
        assert_eq!(
            parts(&|p| p[4][3] = 0.5).err(),
            Some(ReplayError::BadDone {
                index: 3,
                value: 0.5
            })
        );
    }

    #[test]
    fn a_buffer_beyond_memory_is_an_error_not_an_abort() {
        assert_eq!(Replay::new(0).err(), Some(ReplayError::Empty));
        assert!(matches!(
            Replay::new(1_000_000_000_000),
            Err(ReplayError::TooLarge { .. } | ReplayError::Unallocatable { .. })
        ));
    }
}
