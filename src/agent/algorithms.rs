//! The algorithms walker trains, one row each: how to build one from a configuration, how
//! to load its actor alone, what its checkpoint holds, and how reports show it. Adding an
//! algorithm is its file in `learn/`, its preset section and a row here.

use super::config::{AgentConfig, Algo, ConfigError, Preset};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::learn::noisy_actor::{self, ActorAlone, NoisyActorCritic};
use crate::learn::sac::{self, SacActorAlone, SacAgent};
use crate::learn::squashed_gaussian::SquashedGaussianActor;
use crate::learn::study;
use crate::learn::{Algorithm, DeterministicActor, Network, SequentialActor};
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
    /// Whether it reads the entropy temperature's fields (`alpha_lr`, ...).
    pub reads_temperature: bool,
    /// What the dissertation reports of it (None: the study did not run it).
    pub study: Option<StudyClaims>,
    /// A learner, its networks initialised from `rng`.
    pub build: fn(&AgentConfig, &mut Pcg64) -> Box<dyn Algorithm>,
    /// Its actor alone from a state dict, the hidden widths those of the file.
    pub load_actor: fn(&Loaded, [usize; 2]) -> LoadedActor,
    /// The step counts its optimizers have after `updates` updates, in the order of
    /// `Algorithm::optimizers`: what verify expects of a checkpoint.
    pub optimizer_steps: fn(&AgentConfig, u64) -> Vec<u64>,
}

pub const ALGORITHMS: [AlgorithmInfo; 3] = [
    AlgorithmInfo {
        algo: Algo::Td3,
        label: "TD3",
        default_preset: Preset::Thesis,
        colour: (31, 119, 180),
        stream: 2,
        networks: &noisy_actor::NETWORKS,
        reads_temperature: false,
        study: Some(StudyClaims {
            early_score_episode: 100,
            after_pretraining: AfterPretraining::FirstScoreOf300,
        }),
        build: build_td3,
        load_actor: load_td3_actor,
        optimizer_steps: delayed_actor_steps,
    },
    AlgorithmInfo {
        algo: Algo::Ddpg,
        label: "DDPG",
        default_preset: Preset::Thesis,
        colour: (214, 39, 40),
        stream: 1,
        networks: &noisy_actor::NETWORKS,
        reads_temperature: false,
        study: Some(StudyClaims {
            early_score_episode: 200,
            after_pretraining: AfterPretraining::BestMean100,
        }),
        build: build_ddpg,
        load_actor: load_ddpg_actor,
        optimizer_steps: delayed_actor_steps,
    },
    AlgorithmInfo {
        algo: Algo::Sac,
        label: "SAC",
        default_preset: Preset::Paper,
        colour: (44, 160, 44),
        stream: 3,
        networks: &sac::NETWORKS,
        reads_temperature: true,
        study: None,
        build: build_sac,
        load_actor: load_sac_actor,
        optimizer_steps: sac_steps,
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

/// Refuses a configuration that sets fields `algo` does not read (SAC's temperature on
/// another algorithm), which would otherwise be silently ignored.
pub fn check_fields(algo: Algo, config: &AgentConfig) -> Result<(), ConfigError> {
    if algo.info().reads_temperature {
        return Ok(());
    }
    match config.temperature_fields_set().first() {
        Some(field) => Err(ConfigError(format!(
            "config field '{field}' is an entropy temperature's, which {algo} does not have"
        ))),
        None => Ok(()),
    }
}

fn build_td3(config: &AgentConfig, rng: &mut Pcg64) -> Box<dyn Algorithm> {
    let core = study::td3(&config.learner(), rng);
    Box::new(NoisyActorCritic::new(core, config.explore()))
}

fn build_ddpg(config: &AgentConfig, rng: &mut Pcg64) -> Box<dyn Algorithm> {
    let core = study::ddpg(&config.learner(), rng);
    Box::new(NoisyActorCritic::new(core, config.explore()))
}

fn build_sac(config: &AgentConfig, rng: &mut Pcg64) -> Box<dyn Algorithm> {
    Box::new(SacAgent::new(study::sac(&config.sac(), rng)))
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

/// TD3's and DDPG's: the actor every `policy_delay` updates, the critic every update.
fn delayed_actor_steps(config: &AgentConfig, updates: u64) -> Vec<u64> {
    vec![updates / config.policy_delay, updates]
}

/// SAC's: actor and critics every update, the temperature when it is learned.
fn sac_steps(config: &AgentConfig, updates: u64) -> Vec<u64> {
    let alpha = if config.sac().update.autotune {
        updates
    } else {
        0
    };
    vec![updates, updates, alpha]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_algorithm_has_one_row_and_its_own_stream_and_colour() {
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
            let learner = (row.build)(&config, &mut Pcg64::new(1, 0));
            assert_eq!(learner.network_names(), row.networks, "{}", row.label);
            assert_eq!(row.networks[0], "actor");
            assert_eq!(
                learner.optimizers().len(),
                (row.optimizer_steps)(&config, 10).len(),
                "{}",
                row.label
            );
        }
    }

    #[test]
    fn temperature_fields_are_refused_where_nothing_reads_them() {
        let mut td3 = AgentConfig::preset(Preset::Corrected, Algo::Td3);
        assert!(check_fields(Algo::Td3, &td3).is_ok());
        td3.alpha_lr = Some(1e-3);
        let e = check_fields(Algo::Td3, &td3).unwrap_err().to_string();
        assert!(e.contains("'alpha_lr'") && e.contains("td3"), "{e}");
        let sac = AgentConfig::preset(Preset::Paper, Algo::Sac);
        assert!(check_fields(Algo::Sac, &sac).is_ok());
    }
}
