//! eval.csv against the schedule and metrics.csv, and the kept actor's record against the
//! evaluations.

use super::*;

/// eval.csv: an evaluation after each episode `RunConfig::evaluates_after` names, of
/// `eval_episodes` episodes, at the env steps metrics.csv gives; and the best actor is the
/// first best of them. Returns the best evaluation the folder's best actor records, and
/// the rows read (the checkpoint's).
pub(super) fn evaluations(
    dir: &Path,
    config: &RunConfig,
    rows: &[MetricsRow],
    progress: RunState,
    unchecked: &mut Vec<String>,
) -> Result<(Option<BestEval>, Vec<EvalRow>), VerifyError> {
    let path = csv::path::<EvalRow>(dir);
    let best_path = best::path(dir);
    // The episodes after which the run evaluated, from the env steps of each.
    let expected: Vec<&MetricsRow> = rows
        .iter()
        .enumerate()
        .filter(|(i, row)| {
            let before = if *i == 0 { 0 } else { rows[i - 1].env_steps };
            config.evaluates_after(row.episode, before, row.env_steps)
        })
        .map(|(_, row)| row)
        .collect();
    let schedule = match (config.eval_every, config.eval_every_steps) {
        (0, 0) => "the run never evaluates".to_string(),
        (k, 0) => format!("the run evaluates every {k} episodes"),
        (0, n) => format!("the run evaluates every {n} env steps"),
        (k, n) => format!("the run evaluates every {k} episodes and every {n} env steps"),
    };
    let mut evals: Vec<BestEval> = Vec::new();
    let mut read: Vec<EvalRow> = Vec::new();
    if path.is_file() {
        let lines = csv::read_lines::<EvalRow>(dir).map_err(|e| bad(&path, e.what()))?;
        for (i, line) in lines.into_iter().enumerate() {
            // What one row's figures allow: min <= mean <= max, a std within the range.
            let consistent = line.row.as_ref().is_ok_and(|e| {
                e.min <= e.mean
                    && e.mean <= e.max
                    && e.std >= 0.0
                    && e.std <= e.max - e.min + 1e-9 * e.max.abs().max(1.0)
            });
            if line.row.is_ok() && !consistent && (i < expected.len() || progress.is_complete()) {
                return Err(bad(
                    &path,
                    format!(
                        "line {}: its mean, std, min and max cannot be one evaluation's",
                        line.number
                    ),
                ));
            }
            let row = match line.row {
                Ok(row) => row,
                // Past the checkpoint: a live run's half-written row.
                Err(_) if i >= expected.len() && !progress.is_complete() => break,
                Err(why) => {
                    return Err(bad(
                        &path,
                        format!("line {}: not an evaluation row: {why}", line.number),
                    ))
                }
            };
            let eval = BestEval {
                episode: row.episode,
                env_steps: row.env_steps,
                mean: row.mean,
                std: row.std,
                episodes: row.episodes,
            };
            if eval.episode > rows.len() as u64 && !progress.is_complete() {
                break; // past the checkpoint; it is written again on resume
            }
            let want = expected.get(i);
            if want.map(|r| (r.episode, r.env_steps)) != Some((eval.episode, eval.env_steps))
                || eval.episodes != config.eval_episodes
            {
                return Err(bad(
                    &path,
                    format!(
                        "line {}: an evaluation at episode {} ({} env steps, {} episodes), where {schedule} for {}{}",
                        line.number,
                        eval.episode,
                        eval.env_steps,
                        eval.episodes,
                        config.eval_episodes,
                        want.map_or(String::new(), |r| format!(
                            " (this one after episode {}, {} env steps)",
                            r.episode, r.env_steps
                        ))
                    ),
                ));
            }
            evals.push(eval);
            read.push(row);
        }
    }
    if evals.len() != expected.len() {
        return Err(bad(
            &path,
            format!(
                "{} evaluations in {} episodes, where {schedule} ({} expected)",
                evals.len(),
                rows.len(),
                expected.len()
            ),
        ));
    }
    let mut chosen: Option<BestEval> = None;
    for e in &evals {
        if best::improves(chosen.map(|c| c.mean), e.mean) {
            chosen = Some(*e);
        }
    }
    let recorded = if best_path.is_file() {
        Some(best::read_eval(&best_path).map_err(|e| bad_from(&best_path, e))?)
    } else {
        None
    };
    // A live run may have kept an actor after its checkpoint: it is chosen again on resume.
    let live_ahead = !progress.is_complete()
        && recorded.is_some_and(|r| chosen.is_none_or(|c| r.episode > c.episode));
    if !live_ahead {
        match (recorded, chosen) {
            (None, None) => {}
            (Some(r), Some(c)) if same_eval(&r, &c) => {}
            // Runs made before walker kept best actors have none; a removed one makes the
            // report show no best actor, never another one.
            (None, Some(c)) => unchecked.push(format!(
                "{}: no best actor kept (its best evaluation was at episode {}, {})",
                dir.display(),
                c.episode,
                c.mean
            )),
            (Some(r), c) => {
                return Err(bad(
                    &best_path,
                    format!(
                    "records the evaluation at episode {} ({}), but eval.csv's first best is {}",
                    r.episode,
                    r.mean,
                    c.map_or("none".to_string(), |c| format!(
                        "at episode {} ({})",
                        c.episode, c.mean
                    ))
                ),
                ))
            }
        }
    }
    if let Some(r) = recorded {
        actor_file(&best_path, config.algo)?;
        return Ok((Some(r), read));
    }
    Ok((None, read))
}

/// Two records of one evaluation: the CSV prints with `{}`, the metadata with serde_json,
/// both the shortest text that reads back to the same bits.
pub(super) fn same_eval(a: &BestEval, b: &BestEval) -> bool {
    a.episode == b.episode
        && a.env_steps == b.env_steps
        && a.mean.to_bits() == b.mean.to_bits()
        && a.std.to_bits() == b.std.to_bits()
        && a.episodes == b.episodes
}
