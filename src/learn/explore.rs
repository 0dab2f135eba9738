//! How TD3's and DDPG's deterministic actor explores: its settings as config files name them
//! (Gaussian or Ornstein-Uhlenbeck noise, and whether the noisy action is clipped), their
//! rules, and the configuration of the noise process they make (`noise.rs`).

use serde::{Deserialize, Serialize};

use super::algorithm::{non_negative, Refused};
use super::noise::{Exploration, Increments, NoiseConfig};

/// The names of [`ExploreSettings`]' fields, as config files and `--set` spell them.
pub const EXPLORE_FIELDS: [&str; 6] = [
    "exploration",
    "exploration_sigma",
    "ou_theta",
    "ou_increments",
    "ou_reset_each_episode",
    "clip_actions",
];

/// How TD3's and DDPG's deterministic actor explores, as their settings name it: Gaussian
/// noise reads `exploration_sigma`; Ornstein-Uhlenbeck noise also `ou_theta`,
/// `ou_increments` and `ou_reset_each_episode`, which only it has.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExploreSettings {
    pub exploration: Exploration,
    pub exploration_sigma: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ou_theta: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ou_increments: Option<Increments>,
    /// `OUNoise.reset()` before every episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ou_reset_each_episode: Option<bool>,
    /// Clip the noisy action to the action box (the study's DDPG did not).
    pub clip_actions: bool,
}

impl ExploreSettings {
    /// The Ornstein-Uhlenbeck fields beside Gaussian noise, which nothing reads, dropped.
    pub(super) fn drop_inert(table: &mut toml::Table) {
        if table.get("exploration").and_then(|v| v.as_str()) == Some("gaussian") {
            for field in &EXPLORE_FIELDS[2..5] {
                table.remove(*field);
            }
        }
    }

    pub fn check(&self) -> Result<(), Refused> {
        non_negative("exploration_sigma", self.exploration_sigma)?;
        let ou = [
            ("ou_theta", self.ou_theta.is_some()),
            ("ou_increments", self.ou_increments.is_some()),
            (
                "ou_reset_each_episode",
                self.ou_reset_each_episode.is_some(),
            ),
        ];
        for (field, given) in ou {
            match (self.exploration, given) {
                (Exploration::Ou, false) => {
                    return Err(Refused::new(
                        "exploration",
                        "\"ou\"",
                        format!("Ornstein-Uhlenbeck noise needs '{field}'"),
                    ))
                }
                (Exploration::Gaussian, true) => {
                    return Err(Refused::new(
                        field,
                        "(given)",
                        "only Ornstein-Uhlenbeck noise (exploration = \"ou\") reads it",
                    ))
                }
                _ => {}
            }
        }
        if let Some(theta) = self.ou_theta {
            non_negative("ou_theta", theta)?;
        }
        Ok(())
    }

    /// The noise process (Gaussian noise ignores the Ornstein-Uhlenbeck parameters).
    pub fn noise(&self) -> NoiseConfig {
        NoiseConfig {
            kind: self.exploration,
            sigma: self.exploration_sigma,
            theta: self.ou_theta.unwrap_or(0.0),
            increments: self.ou_increments.unwrap_or(Increments::Normal),
        }
    }

    /// How the actor explores.
    pub fn config(&self) -> ExploreConfig {
        ExploreConfig {
            noise: self.noise(),
            reset_noise_each_episode: self.ou_reset_each_episode.unwrap_or(false),
            clip_actions: self.clip_actions,
        }
    }
}

/// How the deterministic actor explores.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExploreConfig {
    pub noise: NoiseConfig,
    /// `OUNoise.reset()` before every episode.
    pub reset_noise_each_episode: bool,
    /// Clip the noisy action to the action box (the study's DDPG did not).
    pub clip_actions: bool,
}
