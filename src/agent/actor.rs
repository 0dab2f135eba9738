//! A trained policy alone: an actor read from a checkpoint, or from a PyTorch state_dict
//! of the study's actor classes or CleanRL's SAC `Actor` (network widths taken from the
//! file).

use std::path::Path;

use super::checkpoint::{self, CheckpointError};
use super::config::{Algo, ReadError, RunConfig};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::env::{Action, Observation};
use crate::learn::DeterministicActor;
use crate::nn::serialize::{Loaded, SerializeError};
use crate::policy::Policy;

pub struct TrainedActor {
    pub algo: Algo,
    net: Box<dyn DeterministicActor>,
}

/// The output width of a Linear weight `[out, in]`.
fn width(file: &Loaded, tensor: &str) -> Result<usize, SerializeError> {
    match file.shape(tensor)?.as_slice() {
        [out, _] => Ok(*out),
        found => Err(file.invalid(format!(
            "tensor '{tensor}' has shape {found:?}, expected a matrix"
        ))),
    }
}

/// A published run's final actor, beside its CSVs (`scripts/publish_results.sh`).
const PUBLISHED_ACTOR: &str = "actor.safetensors";

impl TrainedActor {
    /// An actor from a safetensors state_dict (`fc1`, `fc2`, `mu` for TD3; `fc1`..`fc3`,
    /// `bn1`, `bn2` for DDPG, `num_batches_tracked` may be absent; CleanRL's `fc1`, `fc2`,
    /// `fc_mean`, `fc_logstd`, `action_scale`, `action_bias` for SAC).
    pub fn from_file(algo: Algo, path: &Path) -> Result<TrainedActor, SerializeError> {
        let file = Loaded::read(path)?;
        let hidden = [width(&file, "fc1.weight")?, width(&file, "fc2.weight")?];
        Ok(TrainedActor {
            algo,
            net: (algo.info().load_actor)(&file, hidden)?,
        })
    }

    /// The actor of a run (`DIR`, with `DIR/config.toml`) or of a checkpoint folder.
    pub fn from_checkpoint(
        path: &Path,
    ) -> Result<(TrainedActor, Option<RunConfig>), CheckpointError> {
        let dir =
            checkpoint::locate(path).ok_or_else(|| CheckpointError::Missing(path.to_path_buf()))?;
        let state = checkpoint::read_state(&dir)?;
        let run = dir.parent().filter(|p| RunConfig::path(p).is_file());
        let config = match run {
            Some(p) => Some(RunConfig::read(p).map_err(|e| match e {
                ReadError::Io { path, source } => CheckpointError::Io { path, source },
                ReadError::Invalid(e) => CheckpointError::Config(e),
            })?),
            None => None,
        };
        let actor = TrainedActor::from_file(state.algo, &dir.join("actor.safetensors"))?;
        Ok((actor, config))
    }

    /// The final actor of the `algo` run in `dir`: its checkpoint's, or, in a published copy
    /// of a run (no checkpoint), the `actor.safetensors` beside its CSV files.
    /// Whether the run in `dir` keeps its final actor, where [`TrainedActor::final_of_run`]
    /// looks for it (a published copy may leave it out).
    pub fn final_is_kept(dir: &Path) -> bool {
        TrainedActor::final_path(dir).is_some()
    }

    /// The file of the run's final actor: its checkpoint's `actor.safetensors`, or a
    /// published copy's beside its CSVs.
    pub fn final_path(dir: &Path) -> Option<std::path::PathBuf> {
        match checkpoint::locate(dir) {
            Some(ckpt) => Some(ckpt.join(PUBLISHED_ACTOR)),
            None => Some(dir.join(PUBLISHED_ACTOR)).filter(|p| p.is_file()),
        }
    }

    pub fn final_of_run(dir: &Path, algo: Algo) -> Result<TrainedActor, CheckpointError> {
        let path = TrainedActor::final_path(dir)
            .ok_or_else(|| CheckpointError::Missing(dir.to_path_buf()))?;
        Ok(TrainedActor::from_file(algo, &path)?)
    }

    pub fn act_f32(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        self.net.act(obs)
    }
}

impl Policy for TrainedActor {
    fn act(&mut self, obs: &Observation) -> Action {
        self.act_f32(obs).map(|a| a as f64)
    }
}
