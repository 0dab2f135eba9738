//! The run's counters against each other: metrics.csv against itself, state.json against
//! the configuration, the stop rule and the env-step bound, timing.csv's rows.

use super::*;

/// Reads and checks a run's metrics.csv: the header, episodes numbered 1, 2, ..., env
/// steps the running sum of lengths, rolling means recomputed from the returns to the bit.
/// With `strict` Some(n), rows after the first n that do not parse or do not follow are
/// ignored (a live run's last row may be half-written; they are past its checkpoint and
/// get rewritten).
pub fn read_metrics(dir: &Path, strict: Option<u64>) -> Result<Vec<MetricsRow>, VerifyError> {
    let path = csv::path::<MetricsRow>(dir);
    let lines = csv::read_lines::<MetricsRow>(dir).map_err(|e| bad(&path, e.what()))?;
    let mut rows: Vec<MetricsRow> = Vec::new();
    let mut returns: Vec<f64> = Vec::new();
    for (i, line) in lines.into_iter().enumerate() {
        let number = i as u64 + 1;
        let must = strict.is_none_or(|n| number <= n);
        let row = match line.row {
            Ok(row) => row,
            Err(_) if !must => break,
            Err(why) => return Err(bad(&path, format!("line {}: {why}", line.number))),
        };
        let steps_before = rows.last().map_or(0, |r| r.env_steps);
        let consistent = row.episode == number
            && row.length >= 1
            && steps_before.checked_add(row.length) == Some(row.env_steps);
        if !consistent {
            if !must {
                break;
            }
            return Err(bad(
                &path,
                format!(
                    "line {}: episode {} with {} env steps after {steps_before} and length {}; rows must count episodes 1, 2, ... and env steps by their lengths",
                    line.number,
                    row.episode,
                    row.env_steps,
                    row.length
                ),
            ));
        }
        returns.push(row.ret);
        if (row.mean_10, row.mean_100) != (mean_last(&returns, 10), mean_last(&returns, 100)) {
            if !must {
                break;
            }
            return Err(bad(
                &path,
                format!(
                    "line {}: episode {}'s mean_10 or mean_100 is not the mean of the returns above it",
                    line.number,
                    row.episode
                ),
            ));
        }
        rows.push(row);
    }
    Ok(rows)
}

/// state.json against itself and the run's configuration: the algorithm, the counters one
/// update per env step past `learning_starts` implies, both optimizers' steps, the replay
/// buffer's capacity. A hand-edited state.json fails here (its returns are checked against
/// metrics.csv by the caller).
pub fn checkpoint_state(
    ckpt: &Path,
    config: &RunConfig,
    state: &TrainState,
) -> Result<(), VerifyError> {
    let path = ckpt.join("state.json");
    if state.algo != config.algo {
        return Err(bad(
            &path,
            format!("a {} checkpoint in a {} run", state.algo, config.algo),
        ));
    }
    let agent = &config.agent;
    let capacity = state.replay_capacity as u64;
    let updates = agent.updates_after(state.env_steps);
    let checks = [
        (
            state.returns.len() as u64,
            state.episode,
            "returns recorded",
            "episodes",
        ),
        (
            state.updates,
            updates,
            "updates",
            "updates its env steps imply",
        ),
        (
            capacity,
            agent.buffer_size as u64,
            "replay capacity",
            "configured buffer_size",
        ),
        (
            state.replay_cursor as u64,
            if capacity == 0 {
                0
            } else {
                state.env_steps % capacity
            },
            "as the replay buffer's cursor",
            "env steps (modulo the capacity)",
        ),
    ];
    for (found, expected, what, against) in checks {
        if found != expected {
            return Err(bad(
                &path,
                format!("{found} {what} for {expected} {against}; the run's files disagree"),
            ));
        }
    }
    // TD3's actor steps once per `policy_delay` updates, its critic every update; SAC's
    // actor, critics and temperature each update: the algorithm's row says.
    let steps = agent.optimizer_steps(state.updates);
    if state.optimizer_steps != steps {
        return Err(bad(
            &path,
            format!(
                "optimizer steps {:?} for {} updates, where a {} run has {steps:?}; the run's files disagree",
                state.optimizer_steps, state.updates, config.algo
            ),
        ));
    }
    if state.episode > config.episodes {
        return Err(bad(
            &path,
            format!(
                "{} episodes, more than the {} of config.toml",
                state.episode, config.episodes
            ),
        ));
    }
    Ok(())
}

/// Whether the stop rule is met after `returns`.
pub(super) fn stop_rule_met(agent: &AgentConfig, returns: &[f64]) -> bool {
    agent.stop_mean_return > 0.0
        && !returns.is_empty()
        && mean_last(returns, agent.stop_window) >= agent.stop_mean_return
}

/// Whether `stop_test_mean` ended the run after its last row: the actor kept at that
/// episode, its solved test (solved-best.json, the rule's courses) reaching the mean.
pub(super) fn stopped_by_test(
    dir: &Path,
    config: &RunConfig,
    rows: &[MetricsRow],
) -> Result<bool, VerifyError> {
    let threshold = config.agent.stop_test_mean;
    let (Some(last), true) = (rows.last(), threshold.is_finite()) else {
        return Ok(false);
    };
    let kept = best::of_run(dir).map_err(|e| bad_from(&best::path(dir), e))?;
    let path = dir.join("solved-best.json");
    if kept.is_none_or(|k| k.episode != last.episode) || !path.is_file() {
        return Ok(false);
    }
    let test = read_solved(&path)?;
    Ok(test.seed == evaluate::TEST_SEED
        && test.returns.len() as u64 == evaluate::TEST_EPISODES
        && evaluate::summarize(&test.returns).mean >= threshold)
}

/// The run ended where its rules end it, no earlier and no later: `stopped` exactly when
/// the stop rule (or the kept actor's test, `stop_test_mean`) is met after the last
/// episode, the stop rule never before it, and no episode but the last reaches the
/// env-step bound.
pub(super) fn stop_and_bound(
    dir: &Path,
    config: &RunConfig,
    rows: &[MetricsRow],
    stopped: bool,
) -> Result<(), VerifyError> {
    let metrics = &csv::path::<MetricsRow>(dir);
    let returns: Vec<f64> = rows.iter().map(|r| r.ret).collect();
    let n = rows.len();
    if let Some(early) = (1..n).find(|&i| stop_rule_met(&config.agent, &returns[..i])) {
        return Err(bad(
            metrics,
            format!("the stop rule was met at episode {early}, yet the run went on to {n}"),
        ));
    }
    let by_test = stopped_by_test(dir, config, rows)?;
    if stopped != (stop_rule_met(&config.agent, &returns) || by_test) {
        return Err(bad(
            metrics,
            if stopped {
                format!("state.json says the stop rule ended the run, but the returns to episode {n} do not meet it")
            } else {
                format!("the returns to episode {n} meet the stop rule, but state.json says the run did not stop")
            },
        ));
    }
    if let Some(r) = rows[..n.saturating_sub(1)]
        .iter()
        .find(|r| config.bound_reached(r.env_steps))
    {
        return Err(bad(
            metrics,
            format!(
                "episode {} reached the bound of {} env steps, yet the run went on",
                r.episode, config.max_env_steps
            ),
        ));
    }
    Ok(())
}

/// timing.csv holds a row for each episode done.
pub(super) fn timing(dir: &Path, episodes: u64) -> Result<(), VerifyError> {
    let path = csv::path::<TimingRow>(dir);
    let rows = csv::read::<TimingRow>(dir).map_err(|e| bad(&path, e.what()))?;
    if rows.len() as u64 != episodes {
        return Err(bad(
            &path,
            format!("{} rows for the run's {episodes} episodes", rows.len()),
        ));
    }
    if let Some((k, row)) = rows
        .iter()
        .enumerate()
        .find(|(k, r)| r.episode != *k as u64 + 1)
    {
        return Err(bad(
            &path,
            format!(
                "line {}: episode {} where {} follows",
                k + 2,
                row.episode,
                k + 1
            ),
        ));
    }
    Ok(())
}
