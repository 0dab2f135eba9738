//! PCG64 (XSL-RR 128/64), the default bit generator of `numpy.random`.

use rand::RngCore;
use serde::{Deserialize, Serialize};

use super::SeedSequence;

const MULTIPLIER: u128 = (2549297995355413924u128 << 64) | 4865540595714422341u128;

/// numpy's `PCG64` bit generator, including its one-word buffer for 32-bit draws.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pcg64 {
    state: u128,
    inc: u128,
    has_uint32: bool,
    uinteger: u32,
}

/// Everything a [`Pcg64`] is, as text-safe numbers for checkpoints.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Pcg64State {
    /// The 128-bit LCG state as 32 hex digits.
    pub state: String,
    /// The 128-bit odd increment as 32 hex digits.
    pub inc: String,
    pub has_uint32: bool,
    pub uinteger: u32,
}

impl Pcg64 {
    /// `pcg64_set_seed`: the LCG seeded as PCG's `srandom_r(initstate, initseq)`.
    pub fn new(initstate: u128, initseq: u128) -> Pcg64 {
        let mut rng = Pcg64 {
            state: 0,
            inc: (initseq << 1) | 1,
            has_uint32: false,
            uinteger: 0,
        };
        rng.step();
        rng.state = rng.state.wrapping_add(initstate);
        rng.step();
        rng
    }

    /// `PCG64(seed_sequence)`: four 64-bit words of state, the first two the seed (high word
    /// first), the last two the stream.
    pub fn from_seed_sequence(seq: &SeedSequence) -> Pcg64 {
        let words = seq.generate_state_u64(4);
        let initstate = ((words[0] as u128) << 64) | words[1] as u128;
        let initseq = ((words[2] as u128) << 64) | words[3] as u128;
        Pcg64::new(initstate, initseq)
    }

    /// A generator for one of several independent purposes derived from one seed; the same
    /// `(seed, purpose)` always gives the same stream.
    pub fn for_purpose(seed: u64, purpose: u64) -> Pcg64 {
        Pcg64::from_seed_sequence(&SeedSequence::from_words(&[seed, purpose]))
    }

    #[inline]
    fn step(&mut self) {
        self.state = self.state.wrapping_mul(MULTIPLIER).wrapping_add(self.inc);
    }

    /// `pcg64_next64`.
    #[inline]
    pub fn next_u64_raw(&mut self) -> u64 {
        self.step();
        let hi = (self.state >> 64) as u64;
        let lo = self.state as u64;
        let rot = (self.state >> 122) as u32;
        (hi ^ lo).rotate_right(rot)
    }

    /// `pcg64_next32`: the low half of a fresh 64-bit output, keeping the high half for the
    /// next call.
    #[inline]
    pub fn next_u32_buffered(&mut self) -> u32 {
        if self.has_uint32 {
            self.has_uint32 = false;
            return self.uinteger;
        }
        let next = self.next_u64_raw();
        self.has_uint32 = true;
        self.uinteger = (next >> 32) as u32;
        next as u32
    }

    /// The state as text, for checkpoints; [`Pcg64::restore`] reads it back.
    pub fn save(&self) -> Pcg64State {
        Pcg64State {
            state: format!("{:032x}", self.state),
            inc: format!("{:032x}", self.inc),
            has_uint32: self.has_uint32,
            uinteger: self.uinteger,
        }
    }

    pub fn restore(saved: &Pcg64State) -> Result<Pcg64, RngStateError> {
        let parse = |field: &'static str, text: &str| {
            u128::from_str_radix(text, 16).map_err(|source| RngStateError::NotHex {
                field,
                text: text.to_string(),
                source,
            })
        };
        let inc = parse("inc", &saved.inc)?;
        if inc & 1 == 0 {
            return Err(RngStateError::EvenIncrement(saved.inc.clone()));
        }
        Ok(Pcg64 {
            state: parse("state", &saved.state)?,
            inc,
            has_uint32: saved.has_uint32,
            uinteger: saved.uinteger,
        })
    }
}

impl RngCore for Pcg64 {
    fn next_u32(&mut self) -> u32 {
        self.next_u32_buffered()
    }

    fn next_u64(&mut self) -> u64 {
        self.next_u64_raw()
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        for chunk in dest.chunks_mut(8) {
            let bytes = self.next_u64_raw().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
    }
}

/// A saved generator state that cannot be a PCG64's.
#[derive(Debug, thiserror::Error)]
pub enum RngStateError {
    #[error("generator {field} '{text}' is not a 128-bit hexadecimal number")]
    NotHex {
        field: &'static str,
        text: String,
        #[source]
        source: std::num::ParseIntError,
    },
    #[error("generator inc '{0}' must be odd")]
    EvenIncrement(String),
}
