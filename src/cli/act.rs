//! `walker act`: a trained policy as a filter, observations in, actions out.

use std::io::BufRead;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::actor_source::ActorSource;
use super::output::Out;
use crate::bad_input;
use walker::env::constants::OBS_DIM;

#[derive(Debug, Args)]
#[command(
    about = "Read observations (JSON arrays of 24, one per line) on stdin, write actions (JSON arrays of 4)",
    after_help = "Example: echo '[0,0,0,0,0,0,1,0,1,0,0,1,0,1,1,1,1,1,1,1,1,1,1,1]' | walker act --checkpoint runs/td3-thesis-seed0"
)]
pub struct ActArgs {
    #[command(flatten)]
    source: ActorSource,
}

pub fn run(args: &ActArgs) -> Result<()> {
    let (mut actor, _) = args.source.load()?;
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
                as_written(&line, i)
            ));
        }
        let action = actor.act_f32(&obs);
        // Finite inputs can still overflow inside the network (24 values of 1e37 sum past
        // f32's range): JSON has no NaN, so such an action would print as null. The
        // observation drove it out of range, so it is the input that is refused.
        if action.iter().any(|a| !a.is_finite()) {
            return Err(bad_input!(
                "stdin line {number}: the policy's action {action:?} is not finite (the observation's values are too large for the network)"
            ));
        }
        out.line(&json!(action))?;
        out.flush()?;
    }
    out.flush()
}

/// The `i`-th number of a line that parsed as a JSON array of numbers, as the user wrote
/// it: 1e308 printed from its f64 would be 309 digits long. JSON numbers hold no ',' and
/// the separators' whitespace is trimmed, so splitting on ',' finds each one whole.
fn as_written(line: &str, i: usize) -> &str {
    let inner = line.trim().trim_start_matches('[').trim_end_matches(']');
    inner.split(',').nth(i).map_or("", str::trim)
}
