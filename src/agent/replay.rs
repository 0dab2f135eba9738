//! The replay buffer: a preallocated ring of transitions, sampled uniformly without
//! replacement (`random.sample`, as both listings do) into a reused batch.

use rand::Rng;

use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::learn::Batch;
use crate::rng::Pcg64;

/// Borrowed columns of the filled part: obs, actions, rewards, next_obs, dones.
pub type Stored<'a> = (&'a [f32], &'a [f32], &'a [f32], &'a [f32], &'a [f32]);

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
    /// Allocates all `capacity` slots now (the OS maps the pages when they are first written).
    pub fn new(capacity: usize) -> Replay {
        assert!(
            capacity > 0,
            "a replay buffer needs room for at least one transition"
        );
        Replay {
            capacity,
            len: 0,
            cursor: 0,
            obs: vec![0.0; capacity * OBS_DIM],
            actions: vec![0.0; capacity * ACT_DIM],
            rewards: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * OBS_DIM],
            dones: vec![0.0; capacity],
            picked: Vec::new(),
        }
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

    /// Rebuilds a buffer from [`Replay::stored`] data.
    pub fn restore(capacity: usize, cursor: usize, parts: [Vec<f32>; 5]) -> Result<Replay, String> {
        let [obs, actions, rewards, next_obs, dones] = parts;
        let len = rewards.len();
        if len > capacity
            || cursor >= capacity.max(1)
            || (len < capacity && cursor != len % capacity)
        {
            return Err(format!("replay buffer of {len} transitions, cursor {cursor}, capacity {capacity} is inconsistent"));
        }
        if obs.len() != len * OBS_DIM
            || next_obs.len() != len * OBS_DIM
            || actions.len() != len * ACT_DIM
            || dones.len() != len
        {
            return Err("replay buffer tensors disagree in length".into());
        }
        let mut replay = Replay::new(capacity);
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
        let mut r = Replay::new(5);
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
        let mut r = Replay::new(50);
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
        assert!(Replay::restore(
            10,
            0,
            [o.to_vec(), a.to_vec(), rw.to_vec(), n.to_vec(), d.to_vec()]
        )
        .is_err());
    }
}
