//! The agents: TD3 and DDPG over one actor-critic core, with replay, exploration noise,
//! evaluation, checkpoints and resume; the study's runs in faithful and corrected presets.

pub mod actor;
pub mod bench;
pub mod best;
pub mod checkpoint;
pub mod config;
pub mod evaluate;
pub mod learner;
pub mod lock;
pub mod noise;
pub mod replay;
pub mod run;
pub mod verify;

pub use actor::TrainedActor;
pub use config::{AgentConfig, Algo, Preset, RunConfig, RunSettings};
pub use run::{EpisodeReport, Outcome, TrainError, Trainer};
