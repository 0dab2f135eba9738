//! `walker act`: a trained policy as a filter, observations in, actions out.

use std::io::BufRead;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::output::Out;
use crate::agent::{Algo, TrainedActor};
use crate::bad_input;
use crate::env::constants::OBS_DIM;

#[derive(Debug, Args)]
#[command(
    about = "Read observations (JSON arrays of 24, one per line) on stdin, write actions (JSON arrays of 4)",
    after_help = "Example: echo '[0,0,0,0,0,0,1,0,1,0,0,1,0,1,1,1,1,1,1,1,1,1,1,1]' | walker act --checkpoint runs/td3-thesis-seed0"
)]
pub struct ActArgs {
    /// A run folder or its checkpoint folder.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["algo", "actor"], required_unless_present = "actor")]
    checkpoint: Option<PathBuf>,
    /// The actor's algorithm, with --actor.
    #[arg(long, value_parser = |s: &str| s.parse::<Algo>().map_err(|e| e.to_string()), requires = "actor")]
    algo: Option<Algo>,
    /// A safetensors state_dict of the study's actor class (PyTorch's files work as they are).
    #[arg(long, value_name = "FILE.safetensors", requires = "algo")]
    actor: Option<PathBuf>,
}

pub fn run(args: &ActArgs) -> Result<()> {
    let mut actor = match (&args.checkpoint, args.algo, &args.actor) {
        (Some(dir), _, _) => {
            TrainedActor::from_checkpoint(dir)
                .map_err(|e| bad_input!("--checkpoint {}: {e}", dir.display()))?
                .0
        }
        (None, Some(algo), Some(file)) => TrainedActor::from_file(algo, file)
            .map_err(|e| bad_input!("--actor {}: {e}", file.display()))?,
        _ => {
            return Err(bad_input!(
                "give --checkpoint DIR, or --algo and --actor FILE"
            ))
        }
    };
    let mut out = Out::stdout();
    let stdin = std::io::stdin();
    for (number, line) in stdin.lock().lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let values: Vec<f64> = serde_json::from_str(&line).map_err(|e| {
            bad_input!(
                "stdin line {}: not a JSON array of numbers: {e}",
                number + 1
            )
        })?;
        if values.len() != OBS_DIM || values.iter().any(|v| !v.is_finite()) {
            return Err(bad_input!(
                "stdin line {}: expected {OBS_DIM} finite numbers, found {}",
                number + 1,
                values.len()
            ));
        }
        let obs: [f32; OBS_DIM] = std::array::from_fn(|i| values[i] as f32);
        out.line(&json!(actor.act_f32(&obs)))?;
        out.flush()?;
    }
    out.flush()
}
