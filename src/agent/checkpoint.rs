//! Checkpoints: everything a run needs to continue exactly, written atomically.
//!
//! `DIR/checkpoint/` holds the algorithm's networks, each `NAME.safetensors` (TD3's and
//! DDPG's four with the study's PyTorch module names, so the study's classes load them;
//! SAC's with CleanRL's), every optimizer's moments, the replay buffer and `state.json`
//! (counters, every generator's state, the exploration noise's state). It is
//! written as `checkpoint.tmp/`, then swapped in with renames, so a kill at any moment
//! leaves the previous checkpoint or the new one whole, never a mix.

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::config::{AgentConfig, Algo, ConfigError};
use super::learner::{self, Learner};
use super::replay::{Replay, ReplayError};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::nn::serialize::{self, Loaded, SerializeError, TensorData};
use crate::rng::{Pcg64, Pcg64State};

pub const FORMAT: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RngStates {
    pub env: Pcg64State,
    pub exploration: Pcg64State,
    pub replay: Pcg64State,
    pub update: Pcg64State,
}

/// The counters and generator states of a run at an episode boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainState {
    pub format: u32,
    pub algo: Algo,
    pub episode: u64,
    pub env_steps: u64,
    pub updates: u64,
    /// Each optimizer's steps, in the algorithm's order (TD3, DDPG: actor, critic; SAC:
    /// actor, critic, alpha).
    pub optimizer_steps: Vec<u64>,
    pub returns: Vec<f64>,
    pub stopped: bool,
    pub rng: RngStates,
    pub noise_state: [f64; ACT_DIM],
    pub replay_capacity: usize,
    pub replay_cursor: usize,
    /// Each network file of this checkpoint (`actor`, ...) -> its SHA-256, hex: what a
    /// resume and verify hold the files to. Absent in checkpoints written before it was
    /// recorded.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub networks_sha256: std::collections::BTreeMap<String, String>,
}

/// Why a checkpoint cannot be written or read. Display names the file once; the
/// underlying error is the source.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: no checkpoint here (no state.json)", .0.display())]
    Missing(PathBuf),
    #[error(transparent)]
    Tensor(#[from] SerializeError),
    #[error("{file}: {reason}")]
    Invalid { file: String, reason: String },
    #[error("{file}")]
    Replay {
        file: String,
        #[source]
        source: ReplayError,
    },
    #[error(transparent)]
    Config(#[from] ConfigError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub fn checkpoint_dir(run: &Path) -> PathBuf {
    run.join("checkpoint")
}

/// Where a checkpoint is: `DIR/checkpoint`, or DIR itself when it is one; a half-finished
/// swap (only `checkpoint.old` left) is recovered.
pub fn locate(path: &Path) -> Option<PathBuf> {
    if path.join("state.json").is_file() {
        return Some(path.to_path_buf());
    }
    let current = checkpoint_dir(path);
    if current.join("state.json").is_file() {
        return Some(current);
    }
    let old = path.join("checkpoint.old");
    old.join("state.json").is_file().then_some(old)
}

/// Writes the checkpoint aside (`checkpoint.tmp`) and swaps it in. On error the partial
/// `checkpoint.tmp` is removed (a full disk stays no fuller) and the last checkpoint is
/// untouched.
pub fn save(
    run: &Path,
    state: &TrainState,
    learner: &Learner,
    replay: &Replay,
) -> Result<(), CheckpointError> {
    let tmp = run.join("checkpoint.tmp");
    let written = write_aside(&tmp, state, learner, replay).and_then(|()| {
        // The best evaluation's actor as of this checkpoint: a resume restores it, whatever
        // a later evaluation wrote before a kill.
        let best = super::best::path(run);
        if best.is_file() {
            let copy = tmp.join(super::best::BEST_ACTOR_FILE);
            fs::copy(&best, &copy).map_err(io(&copy))?;
        }
        Ok(())
    });
    let result = written.and_then(|()| swap_in(run, &tmp));
    if result.is_err() {
        // Whatever failed, the temporary is this save's own: gone, so a failed save leaves
        // the folder as it was (the last checkpoint, or `checkpoint.old`, which `locate`
        // recovers). After the rename into place it no longer exists.
        let _ = fs::remove_dir_all(&tmp);
    }
    result
}

/// The swap: current -> old, tmp -> current, drop old. At every point a kill leaves a
/// whole checkpoint that `locate` finds. A run recovered from `checkpoint.old` has no
/// current one: its old one must stay until the new one is in place.
fn swap_in(run: &Path, tmp: &Path) -> Result<(), CheckpointError> {
    let current = checkpoint_dir(run);
    let old = run.join("checkpoint.old");
    if current.exists() {
        if old.exists() {
            fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        fs::rename(&current, &old).map_err(io(&current))?;
    }
    fs::rename(tmp, &current).map_err(io(tmp))?;
    if old.exists() {
        fs::remove_dir_all(&old).map_err(io(&old))?;
    }
    Ok(())
}

fn write_aside(
    tmp: &Path,
    state: &TrainState,
    learner: &Learner,
    replay: &Replay,
) -> Result<(), CheckpointError> {
    if tmp.exists() {
        fs::remove_dir_all(tmp).map_err(io(tmp))?;
    }
    fs::create_dir_all(tmp).map_err(io(tmp))?;
    let meta = HashMap::from([("format".to_string(), "pt".to_string())]);
    let mut state = state.clone();
    for &network in learner.network_names() {
        let bytes = serialize::to_bytes(&learner.state_dict(network), &meta)?;
        serialize::write_atomic(&tmp.join(learner::file_name(network)), &bytes)?;
        state
            .networks_sha256
            .insert(network.to_string(), crate::files::sha256_hex(&bytes));
    }
    let moments = learner.optimizer_moments();
    serialize::save(&tmp.join("optimizer.safetensors"), &moments, &meta)?;
    let (obs, actions, rewards, next_obs, dones) = replay.stored();
    let n = replay.len();
    let tensors = vec![
        TensorData::new("obs", &[n, OBS_DIM], obs),
        TensorData::new("actions", &[n, ACT_DIM], actions),
        TensorData::new("rewards", &[n], rewards),
        TensorData::new("next_obs", &[n, OBS_DIM], next_obs),
        TensorData::new("dones", &[n], dones),
    ];
    serialize::save(&tmp.join("replay.safetensors"), &tensors, &HashMap::new())?;
    let text = serde_json::to_string_pretty(&state).expect("state serialises") + "\n";
    serialize::write_atomic(&tmp.join("state.json"), text.as_bytes())?;
    Ok(())
}

pub fn read_state(dir: &Path) -> Result<TrainState, CheckpointError> {
    let path = dir.join("state.json");
    // Bytes, not text: a file that is not UTF-8 is an unreadable state.json (its reason
    // named), not an I/O failure.
    let bytes = fs::read(&path).map_err(io(&path))?;
    let state: TrainState =
        serde_json::from_slice(&bytes).map_err(|e| CheckpointError::Invalid {
            file: path.display().to_string(),
            reason: e.to_string(),
        })?;
    if state.format != FORMAT {
        return Err(CheckpointError::Invalid {
            file: path.display().to_string(),
            reason: format!(
                "checkpoint format {} (this walker reads {FORMAT})",
                state.format
            ),
        });
    }
    Ok(state)
}

/// Builds the learner and the replay buffer of a checkpoint. Every file is validated; on
/// any error nothing is returned (and nothing on disk is touched).
pub fn load(
    dir: &Path,
    state: &TrainState,
    config: &AgentConfig,
) -> Result<(Learner, Replay), CheckpointError> {
    // The checkpoint's algorithm is its run's (both callers check it first).
    let mut learner = Learner::new(config, &mut Pcg64::new(0, 0));
    for &network in learner.network_names() {
        let path = dir.join(learner::file_name(network));
        let bytes = fs::read(&path).map_err(io(&path))?;
        check_hash(state, network, &path, &bytes)?;
        let file = Loaded::from_bytes(path.display().to_string(), bytes)?;
        learner.load_network(network, &file)?;
    }
    let optimizer = Loaded::read(&dir.join("optimizer.safetensors"))?;
    learner.load_optimizer_state(&optimizer, &state.optimizer_steps, state.updates)?;
    learner.set_exploration_state(state.noise_state);
    let replay_file = Loaded::read(&dir.join("replay.safetensors"))?;
    let len = replay_len(&replay_file)?;
    let parts = [
        replay_file.tensor::<f32>("obs", &[len, OBS_DIM])?,
        replay_file.tensor::<f32>("actions", &[len, ACT_DIM])?,
        replay_file.tensor::<f32>("rewards", &[len])?,
        replay_file.tensor::<f32>("next_obs", &[len, OBS_DIM])?,
        replay_file.tensor::<f32>("dones", &[len])?,
    ];
    let replay =
        Replay::restore(state.replay_capacity, state.replay_cursor, parts).map_err(|source| {
            CheckpointError::Replay {
                file: replay_file.file().to_string(),
                source,
            }
        })?;
    Ok((learner, replay))
}

/// The network file `path` (`network`'s) against the SHA-256 `state` records for it, where
/// it records one.
pub fn check_hash(
    state: &TrainState,
    network: &str,
    path: &Path,
    bytes: &[u8],
) -> Result<(), CheckpointError> {
    match state.networks_sha256.get(network) {
        Some(recorded) if *recorded != crate::files::sha256_hex(bytes) => {
            Err(CheckpointError::Invalid {
                file: path.display().to_string(),
                reason: "its SHA-256 is not the one state.json records for it: not the network this checkpoint saved".into(),
            })
        }
        _ => Ok(()),
    }
}

/// Every network file of the checkpoint in `dir` against the hashes its state records.
pub fn check_hashes(dir: &Path, state: &TrainState) -> Result<(), CheckpointError> {
    for &network in state.algo.info().networks {
        let path = dir.join(learner::file_name(network));
        let bytes = fs::read(&path).map_err(io(&path))?;
        check_hash(state, network, &path, &bytes)?;
    }
    Ok(())
}

/// Transitions in a replay file: the length of its `rewards` vector.
fn replay_len(file: &Loaded) -> Result<usize, CheckpointError> {
    match file.shape("rewards")?.as_slice() {
        [n] => Ok(*n),
        found => Err(CheckpointError::Invalid {
            file: file.file().to_string(),
            reason: format!("tensor 'rewards' has shape {found:?}, expected a vector"),
        }),
    }
}
