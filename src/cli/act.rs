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
        (Some(dir), _, _) => TrainedActor::from_checkpoint(dir)?.0,
        (None, Some(algo), Some(file)) => TrainedActor::from_file(algo, file)?,
        _ => {
            return Err(bad_input!(
                "give --checkpoint DIR, or --algo and --actor FILE"
            ))
        }
    };
    let mut out = Out::stdout();
    let stdin = std::io::stdin();
    // Every input line gets an output line or stops the filter with an error naming it, so
    // outputs stay aligned with inputs (an empty line is an error too, not skipped).
    for (number, line) in stdin.lock().lines().enumerate() {
        let number = number + 1;
        let line = line.map_err(|e| bad_input!("stdin line {number}: {e}"))?;
        if line.trim().is_empty() {
            return Err(bad_input!(
                "stdin line {number}: empty; every line must be an observation"
            ));
        }
        let values: Vec<f64> = serde_json::from_str(&line).map_err(|e| {
            bad_input!("stdin line {number}: not a JSON array of {OBS_DIM} numbers: {e}")
        })?;
        if values.len() != OBS_DIM {
            return Err(bad_input!(
                "stdin line {number}: expected {OBS_DIM} numbers, found {}",
                values.len()
            ));
        }
        // Finite as f32, the networks' type: 1e39 is a finite f64 but infinite as f32.
        let obs: [f32; OBS_DIM] = std::array::from_fn(|i| values[i] as f32);
        if let Some(i) = obs.iter().position(|v| !v.is_finite()) {
            return Err(bad_input!(
                "stdin line {number}: observation[{i}] = {} is not a finite 32-bit number",
                values[i]
            ));
        }
        out.line(&json!(actor.act_f32(&obs)))?;
        out.flush()?;
    }
    out.flush()
}
