//! Gymnasium's `BipedalWalkerHeuristics`, a hand-written gait, ported with NumPy 2's
//! arithmetic: wherever an observation element (a float32) meets a Python float, the Python
//! float is rounded to float32 and the operation runs in float32 (NEP 50). Getting this right
//! is what makes the port's returns equal Gymnasium's on exact physics.

use super::{Action, Observation};

/// A number that is a Python float or a `np.float32`, as the heuristic's state can be.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Num {
    F64(f64),
    F32(f32),
}

impl Num {
    fn as_f32(self) -> f32 {
        match self {
            Num::F64(v) => v as f32,
            Num::F32(v) => v,
        }
    }

    /// Python truthiness.
    fn truthy(self) -> bool {
        match self {
            Num::F64(v) => v != 0.0,
            Num::F32(v) => v != 0.0,
        }
    }

    /// `self += 0.03`.
    fn add(self, d: f64) -> Num {
        match self {
            Num::F64(v) => Num::F64(v + d),
            Num::F32(v) => Num::F32(v + d as f32),
        }
    }

    /// Python's `min(self, b)` for a Python float `b`: `b` if `b < self`, else `self`.
    fn min_with(self, b: f64) -> Num {
        let b_less = match self {
            Num::F64(v) => b < v,
            Num::F32(v) => (b as f32) < v,
        };
        if b_less {
            Num::F64(b)
        } else {
            self
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    StayOnOneLeg,
    PutOtherDown,
    PushOff,
}

const SPEED: f64 = 0.29;
const SUPPORT_KNEE_ANGLE: f64 = 0.1;

/// The heuristic controller. Like Gymnasium's demo loop (`python bipedal_walker.py`), the
/// first action of an episode is zero and later ones answer the latest observation; call
/// [`Heuristic::reset`] at each episode start.
#[derive(Debug, Clone)]
pub struct Heuristic {
    phase: Phase,
    moving_leg: usize,
    supporting_leg: usize,
    supporting_knee_angle: Num,
    started: bool,
}

impl Default for Heuristic {
    fn default() -> Self {
        Heuristic::new()
    }
}

impl Heuristic {
    pub fn new() -> Heuristic {
        Heuristic {
            phase: Phase::StayOnOneLeg,
            moving_leg: 0,
            supporting_leg: 1,
            supporting_knee_angle: Num::F64(SUPPORT_KNEE_ANGLE),
            started: false,
        }
    }

    pub fn reset(&mut self) {
        *self = Heuristic::new();
    }

    /// The next action: zero on the first call of an episode, then `step_heuristic(obs)`.
    pub fn act(&mut self, obs: &Observation) -> Action {
        if !self.started {
            self.started = true;
            return [0.0; 4];
        }
        self.step_heuristic(obs)
    }

    /// `BipedalWalkerHeuristics.step_heuristic(s)`.
    pub fn step_heuristic(&mut self, s: &Observation) -> Action {
        let f = |v: f64| v as f32;
        let moving_base = 4 + 5 * self.moving_leg;
        let supporting_base = 4 + 5 * self.supporting_leg;

        let mut hip_targ: [Option<Num>; 2] = [None, None];
        let mut knee_targ: [Option<Num>; 2] = [None, None];
        let mut hip_todo = [Num::F64(0.0); 2];
        let mut knee_todo = [Num::F64(0.0); 2];

        if self.phase == Phase::StayOnOneLeg {
            hip_targ[self.moving_leg] = Some(Num::F64(1.1));
            knee_targ[self.moving_leg] = Some(Num::F64(-0.6));
            self.supporting_knee_angle = self.supporting_knee_angle.add(0.03);
            if s[2] > f(SPEED) {
                self.supporting_knee_angle = self.supporting_knee_angle.add(0.03);
            }
            self.supporting_knee_angle = self.supporting_knee_angle.min_with(SUPPORT_KNEE_ANGLE);
            knee_targ[self.supporting_leg] = Some(self.supporting_knee_angle);
            if s[supporting_base] < f(0.10) {
                self.phase = Phase::PutOtherDown;
            }
        }
        if self.phase == Phase::PutOtherDown {
            hip_targ[self.moving_leg] = Some(Num::F64(0.1));
            knee_targ[self.moving_leg] = Some(Num::F64(SUPPORT_KNEE_ANGLE));
            knee_targ[self.supporting_leg] = Some(self.supporting_knee_angle);
            if s[moving_base + 4] != 0.0 {
                self.phase = Phase::PushOff;
                self.supporting_knee_angle =
                    Num::F32(s[moving_base + 2]).min_with(SUPPORT_KNEE_ANGLE);
            }
        }
        if self.phase == Phase::PushOff {
            knee_targ[self.moving_leg] = Some(self.supporting_knee_angle);
            knee_targ[self.supporting_leg] = Some(Num::F64(1.0));
            if s[supporting_base + 2] > f(0.88) || s[2] > f(1.2 * SPEED) {
                self.phase = Phase::StayOnOneLeg;
                self.moving_leg = 1 - self.moving_leg;
                self.supporting_leg = 1 - self.moving_leg;
            }
        }

        for leg in 0..2 {
            let base = 4 + 5 * leg;
            if let Some(targ) = hip_targ[leg].filter(|t| t.truthy()) {
                hip_todo[leg] =
                    Num::F32(f(0.9) * (targ.as_f32() - s[base]) - f(0.25) * s[base + 1]);
            }
            if let Some(targ) = knee_targ[leg].filter(|t| t.truthy()) {
                knee_todo[leg] =
                    Num::F32(f(4.0) * (targ.as_f32() - s[base + 2]) - f(0.25) * s[base + 3]);
            }
        }
        let mut a = [0.0f64; 4];
        for leg in 0..2 {
            // PID to keep the head straight, and damping of vertical oscillations.
            let hip = hip_todo[leg].as_f32() - (f(0.9) * (0.0 - s[0]) - f(1.5) * s[1]);
            let knee = knee_todo[leg].as_f32() - f(15.0) * s[3];
            a[2 * leg] = hip as f64;
            a[2 * leg + 1] = knee as f64;
        }
        a.map(|v| (0.5 * v).clamp(-1.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_action_is_zero_then_the_gait_starts() {
        let mut h = Heuristic::new();
        let mut obs = [0.0f32; 24];
        obs[6] = 1.0;
        obs[11] = 1.0;
        assert_eq!(h.act(&obs), [0.0; 4]);
        let a = h.act(&obs);
        assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
        assert!(a[0] > 0.0, "the moving hip swings forward: {a:?}");
    }

    #[test]
    fn python_number_semantics() {
        assert_eq!(Num::F64(0.13).min_with(0.1), Num::F64(0.1));
        assert_eq!(Num::F32(0.05).min_with(0.1), Num::F32(0.05));
        // float32(0.1) is above the double 0.1, yet numpy compares in float32: not less.
        assert_eq!(Num::F32(0.1).min_with(0.1), Num::F32(0.1));
        assert!(!Num::F32(0.0).truthy());
    }
}
