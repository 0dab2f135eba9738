//! numpy's random number stack, ported so that a seed gives numpy's numbers bit for bit:
//! `SeedSequence` (seed expansion), `PCG64` (the bit generator) and the few `Generator`
//! methods Gymnasium's BipedalWalker draws from (`random`, `uniform`, `integers`).
//!
//! [`Pcg64`] also implements `rand::RngCore`, so the learners draw their noise, batches and
//! initial weights from the same kind of generator, whose whole state fits in a checkpoint.

mod pcg64;
mod seed_sequence;

pub use pcg64::{Pcg64, Pcg64State, RngStateError};
pub use seed_sequence::SeedSequence;

/// A `numpy.random.Generator(PCG64(SeedSequence(seed)))`, as `gymnasium.utils.seeding` makes.
pub fn numpy_generator(seed: u64) -> Pcg64 {
    Pcg64::from_seed_sequence(&SeedSequence::new(seed))
}

impl Pcg64 {
    /// `Generator.random()`: 53 random bits scaled into [0, 1).
    pub fn random(&mut self) -> f64 {
        (self.next_u64_raw() >> 11) as f64 * (1.0 / 9007199254740992.0)
    }

    /// `Generator.uniform(low, high)`: `low + (high - low) * random()`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random()
    }

    /// `Generator.integers(low, high)` (int64, high exclusive). Ranges that fit 32 bits use
    /// numpy's buffered Lemire method on 32-bit draws, which take halves of 64-bit outputs.
    ///
    /// # Panics
    /// When `high <= low`, which numpy also refuses.
    pub fn integers(&mut self, low: i64, high: i64) -> i64 {
        assert!(
            high > low,
            "integers: high ({high}) must exceed low ({low})"
        );
        let rng = (high - 1).wrapping_sub(low) as u64;
        if rng == 0 {
            return low;
        }
        let value = if rng <= 0xFFFF_FFFF {
            if rng == 0xFFFF_FFFF {
                self.next_u32_buffered() as u64
            } else {
                self.bounded_lemire_u32(rng as u32) as u64
            }
        } else if rng == u64::MAX {
            self.next_u64_raw()
        } else {
            self.bounded_lemire_u64(rng)
        };
        low.wrapping_add(value as i64)
    }

    fn bounded_lemire_u32(&mut self, rng: u32) -> u32 {
        let rng_excl = rng + 1;
        let mut m = self.next_u32_buffered() as u64 * rng_excl as u64;
        let mut leftover = m as u32;
        if leftover < rng_excl {
            let threshold = (u32::MAX - rng) % rng_excl;
            while leftover < threshold {
                m = self.next_u32_buffered() as u64 * rng_excl as u64;
                leftover = m as u32;
            }
        }
        (m >> 32) as u32
    }

    fn bounded_lemire_u64(&mut self, rng: u64) -> u64 {
        let rng_excl = rng + 1;
        let mut m = self.next_u64_raw() as u128 * rng_excl as u128;
        let mut leftover = m as u64;
        if leftover < rng_excl {
            let threshold = (u64::MAX - rng) % rng_excl;
            while leftover < threshold {
                m = self.next_u64_raw() as u128 * rng_excl as u128;
                leftover = m as u64;
            }
        }
        (m >> 64) as u64
    }
}

#[cfg(test)]
mod tests;
