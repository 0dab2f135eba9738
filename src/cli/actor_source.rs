//! Where `act`, `eval` and `render` get their actor: a run's checkpoint, or a state_dict
//! file with its algorithm named (a PyTorch user's file, or an actor committed under
//! `scripts/results/`).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::bad_input;
use walker::agent::{Algo, RunConfig, TrainedActor};

#[derive(Debug, Clone, Args)]
pub struct ActorSource {
    /// A run folder or its checkpoint folder (its final actor).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["algo", "actor"])]
    pub checkpoint: Option<PathBuf>,
    /// The actor's algorithm (td3, ddpg, sac), with --actor.
    #[arg(long, value_parser = |s: &str| s.parse::<Algo>().map_err(|e| e.to_string()), requires = "actor")]
    pub algo: Option<Algo>,
    /// A safetensors state_dict of the study's actor class or of CleanRL's SAC `Actor`, with
    /// --algo (PyTorch's files work as they are, and so do a checkpoint's actor.safetensors and the actors under
    /// scripts/results/).
    #[arg(long, value_name = "FILE.safetensors", requires = "algo")]
    pub actor: Option<PathBuf>,
    /// With --checkpoint: the actor of the run's best periodic evaluation
    /// (best-actor.safetensors, kept by runs trained with --eval-every) instead of the final one.
    #[arg(long, requires = "checkpoint", conflicts_with_all = ["actor", "algo"])]
    pub best: bool,
}

impl ActorSource {
    pub fn given(&self) -> bool {
        self.checkpoint.is_some() || self.actor.is_some()
    }

    /// The actor, and the configuration of its run when it comes from one.
    pub fn load(&self) -> Result<(TrainedActor, Option<RunConfig>)> {
        match (&self.checkpoint, self.algo, &self.actor) {
            (Some(given), _, _) if self.best => {
                // A run folder, or its checkpoint folder (the best actor lives beside it).
                let dir = if given.join("state.json").is_file() {
                    given.parent().unwrap_or(given)
                } else {
                    given.as_path()
                };
                let file = walker::agent::best::path(dir);
                if !file.is_file() {
                    return Err(bad_input!(
                        "--checkpoint {} --best: no {} there (the run kept no best actor: was it trained with --eval-every?)",
                        dir.display(),
                        walker::agent::best::BEST_ACTOR_FILE
                    ));
                }
                let config =
                    RunConfig::read(dir).map_err(|e| bad_input!("{}", walker::one_line(&e)))?;
                Ok((TrainedActor::from_file(config.algo, &file)?, Some(config)))
            }
            (Some(dir), _, _) => Ok(TrainedActor::from_checkpoint(dir)?),
            (None, Some(algo), Some(file)) => Ok((TrainedActor::from_file(algo, file)?, None)),
            _ => Err(bad_input!(
                "give --checkpoint DIR, or --algo ALGO and --actor FILE"
            )),
        }
    }
}
