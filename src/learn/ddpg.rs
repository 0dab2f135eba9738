//! DDPG (Lillicrap et al. 2016), as the study's listing 8.5 runs it: TD3's update (`td3.rs`)
//! with its three tricks off (one critic head, no target smoothing, the actor updated at
//! every update), as Stable-Baselines3's `DDPG` subclasses `TD3`; its own networks
//! (batch-norm, `DdpgCritic`), settings and builder.

use serde::{Deserialize, Serialize};

use super::algorithm::Refused;
use super::explore::{ExploreSettings, EXPLORE_FIELDS};
use super::networks::{DdpgCritic, SequentialActor, ACT, OBS};
use super::td3::{ActorCritic, LearnerConfig};
use crate::nn::Real;
use crate::rng::Pcg64;

pub type Ddpg<T> = ActorCritic<T, SequentialActor<T>, DdpgCritic<T>>;

/// DDPG's own settings (Lillicrap et al. 2016): how its actor explores; it updates its actor
/// at every update and smooths no target, so TD3's fields are not its.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DdpgSettings {
    #[serde(flatten)]
    pub explore: ExploreSettings,
}

impl DdpgSettings {
    pub const FIELDS: [&'static str; 6] = EXPLORE_FIELDS;

    /// Drops what configurations written before each algorithm had its own settings gave
    /// DDPG at neutral values (`policy_delay = 1`, `target_noise = 0` and its clip, and the
    /// Ornstein-Uhlenbeck fields beside Gaussian noise); TD3's fields at other values would
    /// make another algorithm than this DDPG, and are refused.
    pub fn drop_inert(table: &mut toml::Table) -> Result<(), Refused> {
        if let Some(delay) = table.remove("policy_delay") {
            if delay.as_integer() != Some(1) {
                return Err(Refused::new(
                    "policy_delay",
                    delay,
                    "DDPG updates its actor at every update (a delayed actor is TD3's)",
                ));
            }
        }
        if let Some(sigma) = table.remove("target_noise") {
            let number = sigma.as_float().or(sigma.as_integer().map(|i| i as f64));
            if number != Some(0.0) {
                return Err(Refused::new(
                    "target_noise",
                    sigma,
                    "DDPG's target policy is not smoothed (target noise is TD3's)",
                ));
            }
            table.remove("target_noise_clip");
        }
        ExploreSettings::drop_inert(table);
        Ok(())
    }

    pub fn check(&self) -> Result<(), Refused> {
        self.explore.check()
    }
}

/// Builds DDPG's networks. The listing seeds each network with the same seed, so the
/// targets start equal to their networks; here they are copies.
pub fn ddpg<T: Real>(config: &LearnerConfig, rng: &mut Pcg64) -> Ddpg<T> {
    let actor = SequentialActor::ddpg(OBS, ACT, config.actor_hidden, rng);
    let critic = DdpgCritic::new(OBS, ACT, config.critic_hidden, rng);
    ActorCritic::new(config.update, actor, critic)
}
