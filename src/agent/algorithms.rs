//! The algorithms walker trains, one row each: how to load its actor alone, what its
//! checkpoint holds, how reports show it and what the dissertation claims of it; beside the
//! table, how each builds a learner from the shared settings and its own (`AlgoSettings`,
//! read in `config::algo_settings`) and which optimizer steps verify expects. Adding an
//! algorithm is its file in `learn/` (its update, its settings type, its builder), its preset
//! section, here a row and its arms of `build` and `optimizer_steps` (with its learner
//! configuration from the settings, as `learner` and `sac_with` are), its variant of
//! `AlgoSettings` with its arms there, and its name in `Algo` (the tables' lengths follow).

use super::config::{AgentConfig, Algo, AlgoSettings, Preset};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::learn::noisy_actor::{self, ActorAlone, NoisyActorCritic};
use crate::learn::sac::{self, SacActorAlone, SacAgent, SacConfig, SacLearnerConfig, SacSettings};
use crate::learn::squashed_gaussian::SquashedGaussianActor;
use crate::learn::td3::LearnerConfig;
use crate::learn::{ddpg, td3};
use crate::learn::{Algorithm, DeterministicActor, Network, SequentialActor};
use crate::learn::{TargetNoise, UpdateConfig};
use crate::nn::serialize::{Loaded, SerializeError};
use crate::nn::state_dict::Match;
use crate::rng::Pcg64;

/// What the dissertation reports of an algorithm it studied, as a report checks it
/// (`report::dissertation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StudyClaims {
    /// Its early score: the rolling-100 mean at this episode of a first run.
    pub early_score_episode: u64,
    pub after_pretraining: AfterPretraining,
}

/// How the study reports a run started from pretrained networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AfterPretraining {
    /// The best rolling-100 mean within 500 episodes (DDPG: about 250).
    BestMean100,
    /// The first episode whose score reaches 300, within 400 (TD3).
    FirstScoreOf300,
}

/// An actor alone, or why the file does not hold one.
pub type LoadedActor = Result<Box<dyn DeterministicActor>, SerializeError>;

/// One algorithm's row.
pub struct AlgorithmInfo {
    pub algo: Algo,
    /// As reports and figures name it.
    pub label: &'static str,
    /// The preset a run takes when none is named.
    pub default_preset: Preset,
    /// Its colour in every figure.
    pub colour: (u8, u8, u8),
    /// Its bootstrap streams' base in reports (each interval its own stream), fixed so that
    /// a report's figures do not depend on which other algorithms it compares.
    pub stream: u64,
    /// Its networks as a checkpoint saves them (`NAME.safetensors`), the actor first.
    pub networks: &'static [&'static str],
    /// What the dissertation reports of it (None: the study did not run it).
    pub study: Option<StudyClaims>,
    /// Its actor alone from a state dict, the hidden widths those of the file.
    pub load_actor: fn(&Loaded, [usize; 2]) -> LoadedActor,
}

pub const ALGORITHMS: [AlgorithmInfo; Algo::ALL.len()] = [
    AlgorithmInfo {
        algo: Algo::Td3,
        label: "TD3",
        default_preset: Preset::Thesis,
        colour: (31, 119, 180),
        stream: 2,
        networks: &noisy_actor::NETWORKS,
        study: Some(StudyClaims {
            early_score_episode: 100,
            after_pretraining: AfterPretraining::FirstScoreOf300,
        }),
        load_actor: load_td3_actor,
    },
    AlgorithmInfo {
        algo: Algo::Ddpg,
        label: "DDPG",
        default_preset: Preset::Thesis,
        colour: (214, 39, 40),
        stream: 1,
        networks: &noisy_actor::NETWORKS,
        study: Some(StudyClaims {
            early_score_episode: 200,
            after_pretraining: AfterPretraining::BestMean100,
        }),
        load_actor: load_ddpg_actor,
    },
    AlgorithmInfo {
        algo: Algo::Sac,
        label: "SAC",
        default_preset: Preset::Paper,
        colour: (44, 160, 44),
        stream: 3,
        networks: &sac::NETWORKS,
        study: None,
        load_actor: load_sac_actor,
    },
];

impl Algo {
    /// Its row of [`ALGORITHMS`].
    pub fn info(self) -> &'static AlgorithmInfo {
        ALGORITHMS
            .iter()
            .find(|row| row.algo == self)
            .expect("every algorithm has a row")
    }
}

impl AgentConfig {
    /// A learner of these settings, its networks initialised from `rng`.
    pub fn build(&self, rng: &mut Pcg64) -> Box<dyn Algorithm> {
        match &self.algo {
            AlgoSettings::Td3(own) => {
                let core = td3::td3(&self.learner(), rng);
                Box::new(NoisyActorCritic::new(core, own.explore.config()))
            }
            AlgoSettings::Ddpg(own) => {
                let core = ddpg::ddpg(&self.learner(), rng);
                Box::new(NoisyActorCritic::new(core, own.explore.config()))
            }
            AlgoSettings::Sac(own) => Box::new(SacAgent::new(sac::sac(&self.sac_with(own), rng))),
        }
    }

    /// TD3's or DDPG's learner configuration: its actor's delay and target smoothing are
    /// TD3's own settings, DDPG's are 1 and none.
    ///
    /// # Panics
    /// On SAC's settings.
    pub fn learner(&self) -> LearnerConfig {
        match &self.algo {
            AlgoSettings::Td3(own) => self.learner_with(own.policy_delay, own.target_noise()),
            AlgoSettings::Ddpg(_) => self.learner_with(1, None),
            AlgoSettings::Sac(_) => panic!("SAC's settings make no deterministic actor-critic"),
        }
    }

    /// SAC's learner from the shared settings and its own.
    pub fn sac_with(&self, own: &SacSettings) -> SacLearnerConfig {
        SacLearnerConfig {
            actor_hidden: self.actor_hidden,
            critic_hidden: self.critic_hidden,
            update: SacConfig {
                gamma: self.gamma,
                tau: self.tau,
                target_entropy: own.target_entropy,
                autotune: own.autotune,
                initial_log_alpha: own.initial_alpha.ln(),
                flush_subnormals: self.flush_subnormals,
                actor_optimizer: self.adam(self.actor_lr),
                critic_optimizer: self
                    .adam(self.critic_lr)
                    .with_weight_decay(self.critic_weight_decay),
                alpha_optimizer: self.adam(own.alpha_lr),
            },
        }
    }

    /// TD3's and DDPG's learner from the shared settings, the actor's delay and the target
    /// policy's smoothing (DDPG: 1 and none).
    pub fn learner_with(
        &self,
        policy_delay: u64,
        target_noise: Option<TargetNoise>,
    ) -> LearnerConfig {
        LearnerConfig {
            actor_hidden: self.actor_hidden,
            critic_hidden: self.critic_hidden,
            update: UpdateConfig {
                gamma: self.gamma,
                tau: self.tau,
                policy_delay,
                target_noise,
                max_action: 1.0,
                flush_subnormals: self.flush_subnormals,
                actor_optimizer: self.adam(self.actor_lr),
                critic_optimizer: self
                    .adam(self.critic_lr)
                    .with_weight_decay(self.critic_weight_decay),
            },
        }
    }

    /// The step counts its optimizers have after `updates` updates, in the order of
    /// `Algorithm::optimizers`: what verify expects of a checkpoint. TD3 steps its actor
    /// every `policy_delay` updates, DDPG at every one; SAC steps its actor and critics at
    /// every update, its temperature when it is learned.
    pub fn optimizer_steps(&self, updates: u64) -> Vec<u64> {
        match &self.algo {
            AlgoSettings::Td3(own) => vec![updates / own.policy_delay, updates],
            AlgoSettings::Ddpg(_) => vec![updates, updates],
            AlgoSettings::Sac(own) => {
                vec![updates, updates, if own.autotune { updates } else { 0 }]
            }
        }
    }
}

fn load_td3_actor(file: &Loaded, hidden: [usize; 2]) -> LoadedActor {
    let mut net = SequentialActor::td3(OBS_DIM, ACT_DIM, hidden, &mut Pcg64::new(0, 0));
    net.load_state_dict(file, "", Match::Strict)?;
    Ok(Box::new(ActorAlone::new(net)))
}

fn load_ddpg_actor(file: &Loaded, hidden: [usize; 2]) -> LoadedActor {
    let mut net = SequentialActor::ddpg(OBS_DIM, ACT_DIM, hidden, &mut Pcg64::new(0, 0));
    net.load_state_dict(file, "", Match::Strict)?;
    Ok(Box::new(ActorAlone::new(net)))
}

fn load_sac_actor(file: &Loaded, hidden: [usize; 2]) -> LoadedActor {
    let mut net = SquashedGaussianActor::new(OBS_DIM, ACT_DIM, hidden, &mut Pcg64::new(0, 0));
    net.load_state_dict(file, "", Match::Strict)?;
    Ok(Box::new(SacActorAlone::new(net)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_algorithm_has_one_row_and_its_own_stream_and_colour() {
        // `Algo::ALL` lists every variant: each one's place in it, by an exhaustive match (a
        // new variant does not compile here until it is given one).
        let place = |algo: Algo| match algo {
            Algo::Td3 => 0,
            Algo::Ddpg => 1,
            Algo::Sac => 2,
        };
        for (i, &algo) in Algo::ALL.iter().enumerate() {
            assert_eq!(place(algo), i, "{algo}");
        }
        for algo in Algo::ALL {
            assert_eq!(ALGORITHMS.iter().filter(|r| r.algo == algo).count(), 1);
            assert_eq!(algo.info().algo, algo);
        }
        for (i, a) in ALGORITHMS.iter().enumerate() {
            for b in &ALGORITHMS[i + 1..] {
                assert_ne!(a.stream, b.stream);
                assert_ne!(a.colour, b.colour);
            }
        }
    }

    #[test]
    fn each_row_builds_a_learner_with_the_networks_and_optimizers_it_names() {
        for row in &ALGORITHMS {
            let config = AgentConfig::preset(row.default_preset, row.algo);
            assert_eq!(config.algo(), row.algo);
            let learner = config.build(&mut Pcg64::new(1, 0));
            assert_eq!(learner.network_names(), row.networks, "{}", row.label);
            assert_eq!(row.networks[0], "actor");
            assert_eq!(
                learner.optimizers().len(),
                config.optimizer_steps(10).len(),
                "{}",
                row.label
            );
        }
    }

    #[test]
    fn each_rows_fields_are_what_its_settings_write() {
        // Every field a row names is one its settings write (the Ornstein-Uhlenbeck ones
        // where the noise is), and each is written by exactly the rows naming it.
        for row in &ALGORITHMS {
            let mut config = AgentConfig::preset(row.default_preset, row.algo);
            if let Some(explore) = config.explore_mut() {
                explore.exploration = crate::learn::noise::Exploration::Ou;
                explore.ou_theta = Some(0.15);
                explore.ou_increments = Some(crate::learn::noise::Increments::Normal);
                explore.ou_reset_each_episode = Some(true);
            }
            let own = toml::Table::try_from(config.algo).unwrap();
            let mut written: Vec<&str> = own.keys().map(String::as_str).collect();
            let mut named = AlgoSettings::fields(row.algo).to_vec();
            written.sort();
            named.sort();
            assert_eq!(written, named, "{}", row.label);
        }
    }

    #[test]
    fn another_algorithms_field_is_refused_by_name() {
        let td3 = AgentConfig::preset(Preset::Corrected, Algo::Td3);
        let e = td3
            .with_overrides(&["alpha_lr=0.001".into()])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "'alpha_lr=0.001': config field 'alpha_lr' is SAC's, which TD3 does not read (in a comparison, a config file's [sac] table gives it to SAC alone)"
        );
        let ddpg = AgentConfig::preset(Preset::Corrected, Algo::Ddpg);
        let e = ddpg
            .with_overrides(&["policy_delay=2".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'policy_delay' = 2: DDPG updates its actor at every update"),
            "{e}"
        );
        let e = ddpg
            .with_overrides(&["target_noise=0".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'target_noise' is TD3's, which DDPG does not read"),
            "{e}"
        );
        let sac = AgentConfig::preset(Preset::Paper, Algo::Sac);
        let e = sac
            .with_overrides(&["clip_actions=false".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'clip_actions' is TD3's and DDPG's, which SAC does not read"),
            "{e}"
        );
        let e = td3
            .with_overrides(&["ou_theta=0.15".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("not read by TD3 with these settings"), "{e}");
        let e = td3
            .with_overrides(&["bogus=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown config field 'bogus'"), "{e}");
    }

    #[test]
    fn td3_switches_to_ou_noise_with_its_fields_in_any_order() {
        let td3 = AgentConfig::preset(Preset::Corrected, Algo::Td3);
        let ou = [
            "ou_theta=0.15",
            "exploration=\"ou\"",
            "ou_increments=\"normal\"",
            "ou_reset_each_episode=true",
        ]
        .map(String::from);
        let set = td3.with_overrides(&ou).unwrap();
        let explore = set.explore().unwrap();
        assert_eq!(explore.ou_theta, Some(0.15));
        assert_eq!(explore.exploration, crate::learn::noise::Exploration::Ou);
        let e = td3.with_overrides(&ou[1..2]).unwrap_err().to_string();
        assert!(
            e.contains("Ornstein-Uhlenbeck noise needs 'ou_theta'"),
            "{e}"
        );
        // Back to Gaussian: the base's Ornstein-Uhlenbeck fields go with its noise.
        let ddpg = AgentConfig::preset(Preset::Thesis, Algo::Ddpg);
        let gaussian = ddpg
            .with_overrides(&["exploration=\"gaussian\"".into()])
            .unwrap();
        assert_eq!(gaussian.explore().unwrap().ou_theta, None);
    }
}
