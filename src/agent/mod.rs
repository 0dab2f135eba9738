//! The agents: TD3, DDPG and SAC behind one algorithm table (`algorithms`), with replay, exploration noise,
//! evaluation, checkpoints and resume; the study's runs in faithful and corrected presets.

pub mod actor;
pub mod algorithms;
pub mod bench;
pub mod best;
pub mod checkpoint;
pub mod config;
pub mod csv;
pub mod evaluate;
pub mod learner;
pub mod lock;
pub mod replay;
pub mod run;
pub mod verify;

pub use actor::TrainedActor;
pub use config::{AgentConfig, Algo, Preset, RunConfig, RunSettings};
pub use run::{EpisodeReport, Outcome, TrainError, Trainer};
