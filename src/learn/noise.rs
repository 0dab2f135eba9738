//! Exploration noise added to a deterministic actor's action: Gaussian for TD3,
//! Ornstein-Uhlenbeck for DDPG (faithful and fixed).

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::env::constants::ACT_DIM;
use crate::rng::Pcg64;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Exploration {
    /// `action + N(0, sigma)`, TD3's exploration.
    Gaussian,
    /// Ornstein-Uhlenbeck noise, DDPG's.
    Ou,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Increments {
    /// `random.random()`: uniform on [0, 1), the study's listing (a bug: a positive drift).
    Uniform,
    /// Standard normal, as Ornstein-Uhlenbeck noise is defined.
    Normal,
}

/// What the noise is: its kind and parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseConfig {
    pub kind: Exploration,
    pub sigma: f64,
    pub theta: f64,
    pub increments: Increments,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Noise {
    kind: Exploration,
    sigma: f64,
    theta: f64,
    increments: Increments,
    /// The Ornstein-Uhlenbeck process's state (mu is 0).
    pub state: [f64; ACT_DIM],
}

impl Noise {
    pub fn new(config: NoiseConfig) -> Noise {
        Noise {
            kind: config.kind,
            sigma: config.sigma,
            theta: config.theta,
            increments: config.increments,
            state: [0.0; ACT_DIM],
        }
    }

    /// `OUNoise.reset()`: the state back to mu.
    pub fn reset(&mut self) {
        self.state = [0.0; ACT_DIM];
    }

    /// One sample per action component.
    pub fn sample(&mut self, rng: &mut Pcg64) -> [f64; ACT_DIM] {
        match self.kind {
            Exploration::Gaussian => {
                std::array::from_fn(|_| self.sigma * rng.sample::<f64, _>(StandardNormal))
            }
            Exploration::Ou => {
                for x in self.state.iter_mut() {
                    let w: f64 = match self.increments {
                        Increments::Uniform => rng.random(),
                        Increments::Normal => rng.sample(StandardNormal),
                    };
                    // dx = theta * (mu - x) + sigma * w, with mu = 0.
                    *x += self.theta * (0.0 - *x) + self.sigma * w;
                }
                self.state
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::config::{AgentConfig, Algo, Preset};

    fn long_run_mean(preset: Preset) -> f64 {
        let mut noise = Noise::new(AgentConfig::preset(preset, Algo::Ddpg).noise().unwrap());
        let mut rng = Pcg64::for_purpose(4, 4);
        let n = 20_000;
        (0..n).map(|_| noise.sample(&mut rng)[0]).sum::<f64>() / n as f64
    }

    #[test]
    fn the_studys_ou_noise_drifts_positive_and_the_fix_does_not() {
        // Stationary mean of the faithful process: sigma * E[U] / theta = 0.2 * 0.5 / 0.4.
        let faithful = long_run_mean(Preset::Thesis);
        assert!((faithful - 0.25).abs() < 0.02, "faithful mean {faithful}");
        let fixed = long_run_mean(Preset::Corrected);
        assert!(fixed.abs() < 0.05, "corrected mean {fixed}");
    }

    #[test]
    fn gaussian_noise_has_the_configured_spread() {
        let mut noise = Noise::new(
            AgentConfig::preset(Preset::Thesis, Algo::Td3)
                .noise()
                .unwrap(),
        );
        let mut rng = Pcg64::for_purpose(5, 5);
        let xs: Vec<f64> = (0..10_000).map(|_| noise.sample(&mut rng)[2]).collect();
        let var = xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64;
        assert!((var.sqrt() - 0.1).abs() < 0.005, "sd {}", var.sqrt());
    }
}
