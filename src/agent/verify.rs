//! Whether a run folder is what it says. One place decides it, for `walker train --resume`,
//! for both engines of `walker compare` before they count a run as done, for `--status`,
//! for the report, and for `walker verify`: config.toml against what the run was planned
//! as, metrics.csv against itself (each row's env steps and rolling means recomputed) and
//! against the checkpoint's counters, state.json against the stop rule and the env-step
//! bound, eval.csv against the best actor's record, the networks loadable and finite, the
//! solved tests against their own returns and the test that is asked for, and the SHA-256 of
//! the networks a run started from.
//!
//! A folder that fails is bad input: the error names the file and what is wrong with it.
//! Nothing here writes; a caller that finds a stale solved test removes it itself.

use std::fs;
use std::path::{Path, PathBuf};

use super::best::{self, BestEval};
use super::checkpoint::{self, TrainState};
use super::config::{AgentConfig, Algo, ReadError, RunConfig, RunSettings};
use super::csv::{self, EvalRow, MetricsRow, Row, TimingRow};
use super::evaluate::{self, SolvedFile};
use super::learner;
use super::run::mean_last;
use super::TrainedActor;
use crate::nn::serialize::Loaded;

/// What is wrong with a run folder: the file, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {what}", file.display())]
pub struct VerifyError {
    pub file: PathBuf,
    pub what: String,
}

fn bad(file: impl Into<PathBuf>, what: impl Into<String>) -> VerifyError {
    VerifyError {
        file: file.into(),
        what: what.into(),
    }
}

/// An error of a reader that already names the file: the file named once.
fn bad_from(file: &Path, error: impl std::fmt::Display) -> VerifyError {
    let text = error.to_string();
    let prefix = format!("{}: ", file.display());
    bad(file, text.strip_prefix(&prefix).unwrap_or(&text))
}

/// What a run was planned as (by a comparison); every field is checked against config.toml.
#[derive(Debug, Clone, PartialEq)]
pub struct Expected {
    pub algo: Algo,
    pub seed: u64,
    /// Episodes the plan asks of it (a run may have stopped earlier by its stop rule or
    /// its env-step bound).
    pub episodes: u64,
    /// Its settings, grid values applied; None for a plan from before they were recorded.
    pub settings: Option<RunSettings>,
    /// Where its networks start, as its config.toml must record it (a measured run after
    /// pretraining); None: from its seed.
    pub init_from: Option<String>,
    /// The solved test the plan asks for: (seed, episodes).
    pub test: Option<(u64, u64)>,
}

/// How deep to look.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// Files, counters and the actors (what the engines and the report need; quick).
    Files,
    /// Also every network, the optimizer moments and the replay buffer of the checkpoint
    /// loaded and checked finite (`walker verify`).
    Full,
}

/// Where a verified run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Configured, no episode checkpointed yet (it starts from episode 0).
    Planned,
    /// Checkpointed at `episode`, more to do.
    Partial { episode: u64 },
    /// All episodes done, the stop rule met, or the env-step bound reached.
    Complete { episode: u64 },
}

impl Progress {
    pub fn is_complete(self) -> bool {
        matches!(self, Progress::Complete { .. })
    }
}

/// A run folder that passed.
#[derive(Debug, Clone)]
pub struct Verified {
    pub config: RunConfig,
    pub progress: Progress,
    /// Whether the folder is a published copy (no checkpoint; the final actor beside the
    /// CSV files, as `scripts/publish_results.sh` leaves it).
    pub published: bool,
    /// Solved-test files that belong to another test than the one asked for (or to an
    /// actor that trained on after them): to be removed and run again.
    pub stale: Vec<PathBuf>,
    /// What the folder's files do not allow to check (e.g. a published run's source
    /// networks), said so rather than passed over.
    pub unchecked: Vec<String>,
}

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

/// The run in `dir`, verified as far as its files allow; `expected` when a comparison
/// planned it.
pub fn run_folder(
    dir: &Path,
    expected: Option<&Expected>,
    depth: Depth,
) -> Result<Verified, VerifyError> {
    let config_path = RunConfig::path(dir);
    let config = RunConfig::read(dir).map_err(|e| match e {
        ReadError::Io { source, .. } => bad(&config_path, format!("cannot read it: {source}")),
        ReadError::Invalid(e) => bad_from(&config_path, e),
    })?;
    if let Some(expected) = expected {
        against_plan(&config_path, &config, expected)?;
    }
    let mut unchecked = Vec::new();
    // Read apart from validated: a run configured before a rule was added is still what
    // its files say, but it cannot train again here (a replay or a resume refuses it).
    if let Err(e) = config.agent.validate() {
        unchecked.push(format!(
            "{}: {e} (a rule of this walker, newer than the run or broken by hand): it cannot be replayed or resumed here",
            config_path.display()
        ));
    }
    let ckpt = checkpoint::locate(dir);
    let published = is_published(dir);
    let state = match &ckpt {
        Some(c) => Some(checkpoint::read_state(c).map_err(|e| bad_from(&c.join("state.json"), e))?),
        None => None,
    };
    if let (Some(c), Some(state)) = (&ckpt, &state) {
        checkpoint_state(c, &config, state)?;
    }
    let checkpointed = state.as_ref().map(|s| s.episode);
    // Rows past the checkpoint (none yet: past episode 0) may be half-written by a kill;
    // they are played again. A published copy's are all read strictly.
    let rows = read_metrics(
        dir,
        if published {
            None
        } else {
            Some(checkpointed.unwrap_or(0))
        },
    )?;
    let metrics = csv::path::<MetricsRow>(dir);
    let returns: Vec<f64> = rows.iter().map(|r| r.ret).collect();
    let planned_episodes = expected.map_or(config.episodes, |e| e.episodes);

    // What the run has done: the checkpoint's episodes, or a published run's rows.
    let done = match (&state, published) {
        (Some(state), _) => {
            let n = state.episode as usize;
            if rows.len() < n || returns[..n] != state.returns[..] {
                return Err(bad(
                    &metrics,
                    format!(
                        "{} episodes whose returns do not match the checkpoint's {} (state.json)",
                        rows.len(),
                        state.episode
                    ),
                ));
            }
            if n > 0 && rows[n - 1].env_steps != state.env_steps {
                return Err(bad(
                    &metrics,
                    format!(
                        "episode {n} ends at {} env steps, the checkpoint at {}",
                        rows[n - 1].env_steps,
                        state.env_steps
                    ),
                ));
            }
            Some((state.episode, state.env_steps, state.stopped))
        }
        (None, true) => {
            let stopped =
                stop_rule_met(&config.agent, &returns) || stopped_by_test(dir, &config, &rows)?;
            Some((
                rows.len() as u64,
                rows.last().map_or(0, |r| r.env_steps),
                stopped,
            ))
        }
        (None, false) => {
            // Planned, or killed before its first checkpoint: the rows it wrote are
            // played again from episode 0. More than a checkpoint interval's worth (or any,
            // with none but the last) means a checkpoint was deleted.
            let every = config.checkpoint_every;
            let n = rows.len() as u64;
            // Exactly `every` rows: killed between that row and the first checkpoint.
            if n > 0 && (every == 0 || n > every) {
                return Err(bad(
                    &metrics,
                    format!(
                        "{n} episodes but no checkpoint (checkpoint_every = {every}): it was removed, and the run cannot continue (--force starts it over)"
                    ),
                ));
            }
            None
        }
    };
    let progress = match done {
        None => Progress::Planned,
        Some((episode, env_steps, stopped)) => {
            stop_and_bound(dir, &config, &rows[..episode as usize], stopped)?;
            if episode > planned_episodes {
                return Err(bad(
                    &metrics,
                    format!("{episode} episodes, more than the {planned_episodes} planned"),
                ));
            }
            let complete = config.finished(planned_episodes, episode, env_steps, stopped);
            // Finished by its own config.toml (a plan lowered to a run's checkpoint leaves
            // rows past it that a resume trims), nothing may follow the checkpoint.
            if complete && config.finished(config.episodes, episode, env_steps, stopped) {
                // Nothing is written past a finished run's checkpoint: every row is read
                // strictly, and none may follow its last episode.
                let all = read_metrics(dir, None)?;
                if !published && all.len() as u64 != episode {
                    return Err(bad(
                        &metrics,
                        format!(
                            "{} episodes; the finished run's checkpoint has {episode}",
                            all.len()
                        ),
                    ));
                }
                Progress::Complete { episode }
            } else if complete {
                Progress::Complete { episode }
            } else if episode == 0 {
                Progress::Planned
            } else {
                Progress::Partial { episode }
            }
        }
    };
    let episodes_done = match progress {
        Progress::Planned => 0,
        Progress::Partial { episode } | Progress::Complete { episode } => episode,
    };
    let by_config = done.is_some_and(|(episode, env_steps, stopped)| {
        config.finished(config.episodes, episode, env_steps, stopped)
    });
    if progress.is_complete() && by_config {
        timing(dir, episodes_done)?;
    }
    let best = evaluations(
        dir,
        &config,
        &rows[..episodes_done as usize],
        progress,
        &mut unchecked,
    )?;
    if let (Some(ckpt), Some(best)) = (&ckpt, &best) {
        // The checkpoint's copy is what a resume restores: it must load, and be the run's
        // own once the run is done.
        let kept = ckpt.join(best::BEST_ACTOR_FILE);
        if kept.is_file() {
            let at = best::read_eval(&kept).map_err(|e| bad_from(&kept, e))?;
            actor_file(&kept, config.algo)?;
            if progress.is_complete() && (at != *best || read(&kept)? != read(&best::path(dir))?) {
                return Err(bad(
                    &kept,
                    "not the run's best-actor.safetensors, though the run is finished",
                ));
            }
        }
    }
    // The final actor, and in depth every network of the checkpoint.
    if let Some(ckpt) = &ckpt {
        let state = state.as_ref().expect("a checkpoint has its state");
        if episodes_done > 0 {
            actor_file(&ckpt.join("actor.safetensors"), config.algo)?;
        }
        if depth == Depth::Full {
            // Loading checks each network against state.json's SHA-256 as it reads it.
            full_checkpoint(ckpt, &config.agent, state)?;
        } else {
            checkpoint::check_hashes(ckpt, state).map_err(|e| bad_from(ckpt, e))?;
        }
        if state.networks_sha256.is_empty() {
            unchecked.push(format!(
                "{}: a checkpoint from before walker recorded its networks' SHA-256 (their files are not tied to it)",
                dir.display()
            ));
        }
    } else if published {
        let actor = dir.join("actor.safetensors");
        if actor.is_file() {
            actor_file(&actor, config.algo)?;
        } else {
            unchecked.push(format!(
                "{}: published without its final actor",
                dir.display()
            ));
        }
        if depth == Depth::Full {
            unchecked.push(format!(
                "{}: a published run keeps no checkpoint (critics, optimizer, replay buffer)",
                dir.display()
            ));
        }
    }
    let stale = solved_tests(dir, expected.and_then(|e| e.test), progress, best.is_some())?;
    init_sources(dir, &config, progress, &mut unchecked)?;
    Ok(Verified {
        config,
        progress,
        published,
        stale,
        unchecked,
    })
}

/// config.toml against the plan: algorithm, seed, settings, where its networks start.
fn against_plan(path: &Path, config: &RunConfig, expected: &Expected) -> Result<(), VerifyError> {
    if config.algo != expected.algo {
        return Err(bad(
            path,
            format!("a {} run, planned as {}", config.algo, expected.algo),
        ));
    }
    if config.seed != expected.seed {
        return Err(bad(
            path,
            format!("seed {}, planned as seed {}", config.seed, expected.seed),
        ));
    }
    if let Some(settings) = &expected.settings {
        let found = config.settings();
        if found != *settings {
            return Err(bad(
                path,
                format!(
                    "its settings are not the ones planned in compare.toml ({})",
                    settings_difference(settings, &found)
                ),
            ));
        }
    }
    let source = config.init_from.as_ref().map(|i| i.checkpoint.as_str());
    // Plans that record their settings are this walker's, which records sources exactly.
    let same = if expected.settings.is_some() {
        source == expected.init_from.as_deref()
    } else {
        same_source(source, expected.init_from.as_deref())
    };
    if !same {
        return Err(bad(
            path,
            format!(
                "its networks start from {}, planned from {}",
                source.unwrap_or("its seed"),
                expected.init_from.as_deref().unwrap_or("its seed")
            ),
        ));
    }
    Ok(())
}

/// Whether a recorded source is the planned one. Comparisons record it relative to the
/// run's folder (`../td3-seed0-pretrain`); walkers before that recorded the checkpoint as
/// reached from where the comparison ran (`runs/cmp/td3-seed0-pretrain/checkpoint`): the
/// same run when it ends in the planned folder's name.
fn same_source(recorded: Option<&str>, planned: Option<&str>) -> bool {
    match (recorded, planned) {
        (None, None) => true,
        (Some(r), Some(p)) => {
            let r = Path::new(r);
            let r = if r.ends_with("checkpoint") {
                r.parent().unwrap_or(r)
            } else {
                r
            };
            r == Path::new(p)
                || Path::new(p)
                    .file_name()
                    .is_some_and(|name| r.ends_with(name))
        }
        _ => false,
    }
}

/// The first fields in which two settings differ, as `field: planned -> found`.
fn settings_difference(planned: &RunSettings, found: &RunSettings) -> String {
    let flatten = |s: &RunSettings| -> Vec<(String, String)> {
        let table = toml::Table::try_from(s).expect("settings serialise");
        let mut out = Vec::new();
        for (k, v) in table {
            match v {
                toml::Value::Table(t) => out.extend(
                    t.into_iter()
                        .map(|(k2, v2)| (format!("{k}.{k2}"), v2.to_string())),
                ),
                v => out.push((k, v.to_string())),
            }
        }
        out
    };
    let (a, b) = (flatten(planned), flatten(found));
    let diffs: Vec<String> = a
        .iter()
        .filter_map(|(k, v)| {
            let other = b.iter().find(|(k2, _)| k2 == k).map(|(_, v2)| v2.as_str());
            (other != Some(v.as_str()))
                .then(|| format!("{k}: planned {v}, found {}", other.unwrap_or("nothing")))
        })
        .take(3)
        .collect();
    diffs.join("; ")
}

/// Whether the run folder `dir` is a published copy (`scripts/publish_results.sh`): its CSVs,
/// config, solved tests and actors only. A run walker trains always has its lock file and,
/// once it has episodes, a checkpoint; a published copy has episodes and neither.
pub fn is_published(dir: &Path) -> bool {
    checkpoint::locate(dir).is_none()
        && !dir.join(super::lock::LOCK_FILE).exists()
        && fs::metadata(csv::path::<MetricsRow>(dir))
            .is_ok_and(|m| m.len() > MetricsRow::HEADER.len() as u64 + 1)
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
    let steps = (config.algo.info().optimizer_steps)(agent, state.updates);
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
fn stop_rule_met(agent: &AgentConfig, returns: &[f64]) -> bool {
    agent.stop_mean_return > 0.0
        && !returns.is_empty()
        && mean_last(returns, agent.stop_window) >= agent.stop_mean_return
}

/// Whether `stop_test_mean` ended the run after its last row: the actor kept at that
/// episode, its solved test (solved-best.json, the rule's courses) reaching the mean.
fn stopped_by_test(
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
fn stop_and_bound(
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
fn timing(dir: &Path, episodes: u64) -> Result<(), VerifyError> {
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

/// eval.csv: an evaluation after each episode `RunConfig::evaluates_after` names, of
/// `eval_episodes` episodes, at the env steps metrics.csv gives; and the best actor is the
/// first best of them. Returns the best evaluation the folder's best actor records.
fn evaluations(
    dir: &Path,
    config: &RunConfig,
    rows: &[MetricsRow],
    progress: Progress,
    unchecked: &mut Vec<String>,
) -> Result<Option<BestEval>, VerifyError> {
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
        return Ok(Some(r));
    }
    Ok(None)
}

/// Two records of one evaluation: the CSV prints with `{}`, the metadata with serde_json,
/// both the shortest text that reads back to the same bits.
fn same_eval(a: &BestEval, b: &BestEval) -> bool {
    a.episode == b.episode
        && a.env_steps == b.env_steps
        && a.mean.to_bits() == b.mean.to_bits()
        && a.std.to_bits() == b.std.to_bits()
        && a.episodes == b.episodes
}

fn read(path: &Path) -> Result<Vec<u8>, VerifyError> {
    fs::read(path).map_err(|e| bad(path, format!("cannot read it: {e}")))
}

/// An actor file of `algo` that loads, every weight finite.
fn actor_file(path: &Path, algo: Algo) -> Result<(), VerifyError> {
    TrainedActor::from_file(algo, path).map_err(|e| bad_from(path, e))?;
    finite_file(path)
}

fn finite_file(path: &Path) -> Result<(), VerifyError> {
    let loaded = Loaded::read(path).map_err(|e| bad_from(path, e))?;
    if let Some(tensor) = loaded.first_non_finite() {
        return Err(bad(
            path,
            format!("tensor '{tensor}' holds a value that is not finite"),
        ));
    }
    Ok(())
}

/// Every file of the checkpoint loads as the run's configuration builds it, finite, and
/// the replay buffer holds what the counters say.
fn full_checkpoint(
    ckpt: &Path,
    agent: &AgentConfig,
    state: &TrainState,
) -> Result<(), VerifyError> {
    let (_learner, replay) = checkpoint::load(ckpt, state, agent).map_err(|e| bad_from(ckpt, e))?;
    let capacity = state.replay_capacity as u64;
    if replay.len() as u64 != state.env_steps.min(capacity) {
        return Err(bad(
            ckpt.join("replay.safetensors"),
            format!(
                "{} transitions for {} env steps (capacity {capacity})",
                replay.len(),
                state.env_steps
            ),
        ));
    }
    for &network in state.algo.info().networks {
        finite_file(&ckpt.join(learner::file_name(network)))?;
    }
    finite_file(&ckpt.join("optimizer.safetensors"))?;
    finite_file(&ckpt.join("replay.safetensors"))
}

/// A solved test's file (`solved.json`, `solved-best.json`), as written.
pub fn read_solved(path: &Path) -> Result<SolvedFile, VerifyError> {
    let bytes = read(path)?;
    serde_json::from_slice(&bytes).map_err(|e| bad(path, e.to_string()))
}

/// `solved.json` and `solved-best.json`: their summary recomputed from their returns; those
/// of another test than `test`, of a run not finished, or of a best actor the run no
/// longer has, are stale.
fn solved_tests(
    dir: &Path,
    test: Option<(u64, u64)>,
    progress: Progress,
    has_best: bool,
) -> Result<Vec<PathBuf>, VerifyError> {
    let mut stale = Vec::new();
    let actors = [TrainedActor::final_path(dir), Some(best::path(dir))];
    for ((name, wanted), actor) in [("solved.json", true), ("solved-best.json", has_best)]
        .into_iter()
        .zip(actors)
    {
        let path = dir.join(name);
        if !path.is_file() {
            continue;
        }
        let file = read_solved(&path)?;
        let recomputed = evaluate::summarize(&file.returns);
        if recomputed != file.summary {
            return Err(bad(
                &path,
                "its summary (mean, std, min, max, episodes, solved) is not that of its returns",
            ));
        }
        let other_test = test.is_some_and(|(seed, episodes)| {
            file.seed != seed || file.returns.len() as u64 != episodes
        });
        if other_test || !progress.is_complete() || !wanted {
            stale.push(path);
            continue;
        }
        // A test names the actor file that played it: one swapped in since is refused.
        if let Some(actor) = actor.filter(|a| a.is_file()) {
            if file
                .names_another_actor(&actor)
                .map_err(|e| bad_from(&actor, e))?
            {
                return Err(bad(
                    &path,
                    format!(
                        "its actor_sha256 is not that of {}: the test of another actor",
                        actor.display()
                    ),
                ));
            }
        }
    }
    Ok(stale)
}

/// The networks a run started from: when their source is still there, its files must be
/// the ones whose SHA-256 config.toml records.
fn init_sources(
    dir: &Path,
    config: &RunConfig,
    progress: Progress,
    unchecked: &mut Vec<String>,
) -> Result<(), VerifyError> {
    let Some(init) = &config.init_from else {
        return Ok(());
    };
    if init.sha256.is_empty() {
        return Ok(()); // planned; recorded when the run starts
    }
    // A comparison records its sources relative to the run's folder; an absolute path
    // stays what it is under join.
    let source = dir.join(&init.checkpoint);
    let Some(ckpt) = checkpoint::locate(&source) else {
        unchecked.push(format!(
            "{}: its initial networks' source {} is not here to hash",
            dir.display(),
            init.checkpoint
        ));
        return Ok(());
    };
    for &network in config.algo.info().networks {
        let path = ckpt.join(learner::file_name(network));
        let digest = crate::files::sha256_hex(&read(&path)?);
        if init.sha256.get(network) != Some(&digest) {
            let what = format!(
                "its initial {network} was {}, whose SHA-256 is no longer the one recorded",
                path.display()
            );
            // A run that still has to start from it cannot; one that has its own checkpoint
            // no longer needs it (its source trained on, or was trained again).
            if progress == Progress::Planned {
                return Err(bad(RunConfig::path(dir), what));
            }
            unchecked.push(format!("{}: {what}", dir.display()));
            return Ok(());
        }
    }
    Ok(())
}

#[cfg(test)]
#[path = "verify_tests.rs"]
mod tests;
