//! Each check of a run folder, by a real run's folder edited the way a hand or a bug would.

use std::fs;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use super::*;
use crate::agent::config::Preset;
use crate::agent::Trainer;

/// A small TD3 run: 6 episodes, learning within them, evaluated every 2, checkpointed
/// after each episode.
fn config(episodes: u64) -> RunConfig {
    let mut agent = AgentConfig::preset(Preset::Corrected, Algo::Td3);
    agent.actor_hidden = [16, 16];
    agent.critic_hidden = [16, 16];
    agent.batch_size = 16;
    agent.learning_starts = 100;
    RunConfig {
        algo: Algo::Td3,
        preset: Preset::Corrected,
        episodes,
        seed: 5,
        hardcore: false,
        eval_every: 2,
        eval_every_steps: 0,
        eval_episodes: 1,
        checkpoint_every: 1,
        max_env_steps: 0,
        physics: crate::physics::backend_name().to_string(),
        kernel: crate::nn::kernel::active().name().to_string(),
        cpu: crate::nn::kernel::cpu_name(),
        agent,
        init_from: None,
    }
}

fn trained(dir: &Path, episodes: u64) -> RunConfig {
    let c = config(episodes);
    let mut t = Trainer::create(dir, c.clone(), false, None).unwrap();
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    c
}

fn expected(c: &RunConfig) -> Expected {
    Expected {
        algo: c.algo,
        seed: c.seed,
        episodes: c.episodes,
        settings: Some(c.settings()),
        init_from: None,
        test: Some((1000, 2)),
    }
}

fn check(dir: &Path, c: &RunConfig) -> Result<Verified, VerifyError> {
    run_folder(dir, Some(&expected(c)), Depth::Full)
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = fs::read_to_string(path).unwrap();
    fs::write(path, f(text)).unwrap();
}

fn err(dir: &Path, c: &RunConfig) -> String {
    check(dir, c).unwrap_err().to_string()
}

#[test]
fn a_finished_run_passes_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 6);
    let v = check(dir.path(), &c).unwrap();
    assert_eq!(v.state, RunState::Complete { episode: 6 });
    assert!(v.stale.is_empty() && v.unchecked.is_empty() && !v.published);
}

#[test]
fn config_toml_must_be_the_planned_run() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 3);
    let mut other = c.clone();
    other.seed = 6;
    let e = run_folder(dir.path(), Some(&expected(&other)), Depth::Files)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("config.toml") && e.contains("seed 5, planned as seed 6"),
        "{e}"
    );
    let mut other = c.clone();
    other.algo = Algo::Ddpg;
    let e = run_folder(dir.path(), Some(&expected(&other)), Depth::Files)
        .unwrap_err()
        .to_string();
    assert!(e.contains("a td3 run, planned as ddpg"), "{e}");
    let mut other = c.clone();
    other.agent.tau = 0.5;
    let e = run_folder(dir.path(), Some(&expected(&other)), Depth::Files)
        .unwrap_err()
        .to_string();
    assert!(e.contains("agent.tau: planned 0.5, found 0.005"), "{e}");
}

#[test]
fn a_row_appended_to_metrics_csv_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 3);
    let m = dir.path().join("metrics.csv");
    let last = fs::read_to_string(&m)
        .unwrap()
        .lines()
        .last()
        .unwrap()
        .to_string();
    let f: Vec<&str> = last.split(',').collect();
    // A plausible next row: numbered on, steps added up, means recomputed.
    edit(&m, |t| {
        let rets: Vec<f64> = t
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .chain([500.0])
            .collect();
        let steps: u64 = f[1].parse::<u64>().unwrap() + 10;
        let mean = mean_last(&rets, 10);
        t + &format!("4,{steps},500,10,{mean},{mean},,,\n")
    });
    let e = err(dir.path(), &c);
    assert!(
        e.contains("metrics.csv") && e.contains("the finished run's checkpoint has 3"),
        "{e}"
    );
}

#[test]
fn an_edited_return_or_mean_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 3);
    let m = dir.path().join("metrics.csv");
    let original = fs::read_to_string(&m).unwrap();
    edit(&m, |t| {
        let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
        let mut f: Vec<String> = lines[2].split(',').map(str::to_string).collect();
        f[5] = "250".into();
        lines[2] = f.join(",");
        lines.join("\n") + "\n"
    });
    let e = err(dir.path(), &c);
    assert!(e.contains("line 3") && e.contains("mean_100"), "{e}");
    fs::write(&m, &original).unwrap();
    check(dir.path(), &c).unwrap();
}

#[test]
fn state_json_claiming_a_stop_or_other_counts_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 2);
    let state = dir.path().join("checkpoint/state.json");
    let original = fs::read_to_string(&state).unwrap();
    edit(&state, |t| {
        t.replace("\"stopped\": false", "\"stopped\": true")
    });
    let e = err(dir.path(), &c);
    assert!(e.contains("stop rule"), "{e}");
    fs::write(&state, &original).unwrap();
    edit(&state, |t| {
        t.replacen("\"episode\": 2", "\"episode\": 4", 1)
    });
    let e = err(dir.path(), &c);
    assert!(
        e.contains("state.json") && e.contains("returns recorded"),
        "{e}"
    );
    fs::write(&state, &original).unwrap();
    let s: serde_json::Value = serde_json::from_str(&original).unwrap();
    let updates = s["updates"].as_u64().unwrap();
    edit(&state, |t| {
        t.replacen(
            &format!("\"updates\": {updates}"),
            &format!("\"updates\": {}", updates + 1),
            1,
        )
    });
    let e = err(dir.path(), &c);
    assert!(e.contains("updates its env steps imply"), "{e}");
    fs::write(&state, &original).unwrap();
    check(dir.path(), &c).unwrap();
}

#[test]
fn a_run_ended_by_its_env_step_bound_is_complete_and_one_that_ran_past_it_is_refused() {
    let unbounded = tempfile::tempdir().unwrap();
    trained(unbounded.path(), 3);
    let rows = read_metrics(unbounded.path(), None).unwrap();
    let first = rows[0].env_steps;
    // The same files under a bound the first episode reached: the run went on past it.
    edit(&unbounded.path().join("config.toml"), |t| {
        t.replace("max_env_steps = 0", &format!("max_env_steps = {first}"))
    });
    let e = run_folder(unbounded.path(), None, Depth::Files)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("episode 1 reached the bound of {first} env steps")),
        "{e}"
    );
    // Bounded one step later, a run stops after its second episode, and is complete.
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(20);
    c.max_env_steps = first + 1;
    let mut t = Trainer::create(dir.path(), c.clone(), false, None).unwrap();
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    drop(t);
    assert_eq!(
        check(dir.path(), &c).unwrap().state,
        RunState::Complete { episode: 2 }
    );
}

#[test]
fn a_truncated_or_non_finite_actor_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 2);
    let best = dir.path().join("checkpoint").join(best::BEST_ACTOR_FILE);
    let bytes = fs::read(&best).unwrap();
    fs::write(&best, &bytes[..bytes.len() / 2]).unwrap();
    let e = err(dir.path(), &c);
    assert!(e.contains("checkpoint/best-actor.safetensors"), "{e}");
    fs::write(&best, &bytes).unwrap();
    check(dir.path(), &c).unwrap();
    // A NaN in the final actor: the last 4 bytes are the last weight of `mu.bias`.
    let actor = dir.path().join("checkpoint/actor.safetensors");
    let mut bytes = fs::read(&actor).unwrap();
    let n = bytes.len();
    bytes[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
    fs::write(&actor, &bytes).unwrap();
    let e = err(dir.path(), &c);
    assert!(
        e.contains("actor.safetensors") && e.contains("finite"),
        "{e}"
    );
    assert_eq!(
        e.matches("actor.safetensors").count(),
        1,
        "the file named once: {e}"
    );
}

#[test]
fn a_best_actor_that_is_not_the_first_best_evaluation_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 6);
    let eval = dir.path().join("eval.csv");
    edit(&eval, |t| {
        let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
        let mut f: Vec<String> = lines[1].split(',').map(str::to_string).collect();
        // A higher mean, its max raised to match: one evaluation's figures still.
        f[2] = "1000".into();
        f[5] = "1000".into();
        lines[1] = f.join(",");
        lines.join("\n") + "\n"
    });
    let e = err(dir.path(), &c);
    assert!(
        e.contains("best-actor.safetensors") && e.contains("first best"),
        "{e}"
    );
}

#[test]
fn an_evaluation_row_whose_figures_disagree_is_refused() {
    for (field, value) in [(2, "1000"), (4, "1000"), (3, "-1"), (3, "5000")] {
        let dir = tempfile::tempdir().unwrap();
        let c = trained(dir.path(), 4);
        edit(&dir.path().join("eval.csv"), |t| {
            let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
            let mut f: Vec<String> = lines[1].split(',').map(str::to_string).collect();
            f[field] = value.into();
            lines[1] = f.join(",");
            lines.join("\n") + "\n"
        });
        let e = err(dir.path(), &c);
        assert!(
            e.contains("eval.csv")
                && e.contains("line 2")
                && e.contains("cannot be one evaluation's"),
            "field {field} = {value}: {e}"
        );
    }
}

#[test]
fn a_solved_test_of_another_seed_or_length_is_stale_and_a_forged_one_refused() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 2);
    let returns = vec![-100.0, -90.0];
    let file = SolvedFile {
        summary: evaluate::summarize(&returns),
        seed: 1000,
        returns: returns.clone(),
        actor_sha256: None,
    };
    let path = dir.path().join("solved.json");
    fs::write(&path, serde_json::to_string(&file).unwrap()).unwrap();
    assert!(check(dir.path(), &c).unwrap().stale.is_empty());
    let mut asked = expected(&c);
    asked.test = Some((7, 50));
    let v = run_folder(dir.path(), Some(&asked), Depth::Files).unwrap();
    assert_eq!(v.stale, vec![path.clone()]);
    let mut forged = file.clone();
    forged.summary.mean = 310.0;
    forged.summary.solved = true;
    fs::write(&path, serde_json::to_string(&forged).unwrap()).unwrap();
    let e = err(dir.path(), &c);
    assert!(
        e.contains("solved.json") && e.contains("not that of its returns"),
        "{e}"
    );
}

#[test]
fn a_network_swapped_into_the_checkpoint_or_a_test_of_another_actor_is_refused() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let c = trained(a.path(), 2);
    let mut other = config(2);
    other.seed = 6;
    let mut t = Trainer::create(b.path(), other, false, None).unwrap();
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    let state = checkpoint::read_state(&a.path().join("checkpoint")).unwrap();
    assert_eq!(
        state.networks_sha256.keys().collect::<Vec<_>>(),
        ["actor", "actor_target", "critic", "critic_target"],
        "state.json names every network it saved"
    );
    // Another run's actor, of the same shapes, in this run's checkpoint.
    let actor = a.path().join("checkpoint/actor.safetensors");
    let original = fs::read(&actor).unwrap();
    fs::copy(b.path().join("checkpoint/actor.safetensors"), &actor).unwrap();
    let e = err(a.path(), &c);
    assert!(
        e.contains("actor.safetensors") && e.contains("state.json records"),
        "{e}"
    );
    let resumed = Trainer::resume(a.path(), Some(3), None);
    assert!(
        resumed.is_err(),
        "a resume holds the files to state.json too"
    );
    fs::write(&actor, &original).unwrap();
    check(a.path(), &c).unwrap();
    // A solved test naming the actor that played it, then the actor file swapped.
    let returns = vec![-100.0, -90.0];
    let test = SolvedFile {
        summary: evaluate::summarize(&returns),
        seed: 1000,
        returns,
        actor_sha256: Some(crate::files::sha256_hex(&original)),
    };
    test.write(&a.path().join("solved.json")).unwrap();
    check(a.path(), &c).unwrap();
    let mut forged = test.clone();
    forged.actor_sha256 =
        Some(crate::files::sha256_of(&b.path().join("checkpoint/actor.safetensors")).unwrap());
    forged.write(&a.path().join("solved.json")).unwrap();
    let e = err(a.path(), &c);
    assert!(
        e.contains("solved.json") && e.contains("the test of another actor"),
        "{e}"
    );
}

#[test]
fn a_run_killed_between_its_first_interval_and_its_checkpoint_starts_again() {
    // Two episodes with a checkpoint every two: killed after the second row, before the
    // checkpoint, the folder holds exactly one interval of rows and none.
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(2);
    c.checkpoint_every = 2;
    let mut t = Trainer::create(dir.path(), c.clone(), false, None).unwrap();
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    drop(t);
    fs::remove_dir_all(dir.path().join("checkpoint")).unwrap();
    fs::remove_file(dir.path().join(best::BEST_ACTOR_FILE)).unwrap();
    assert_eq!(check(dir.path(), &c).unwrap().state, RunState::Planned);
}

#[test]
fn an_evaluation_row_appended_to_a_finished_run_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let c = trained(dir.path(), 2);
    let eval = dir.path().join("eval.csv");
    edit(&eval, |t| t + "4,999,310,1,309,311,1\n");
    let e = err(dir.path(), &c);
    assert!(e.contains("eval.csv"), "{e}");
}

#[test]
fn metrics_without_their_checkpoint_are_refused_whatever_the_interval() {
    for every in [0, 1] {
        let dir = tempfile::tempdir().unwrap();
        let mut c = config(2);
        c.checkpoint_every = every;
        let mut t = Trainer::create(dir.path(), c.clone(), false, None).unwrap();
        t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
        drop(t);
        fs::remove_dir_all(dir.path().join("checkpoint")).unwrap();
        let e = err(dir.path(), &c);
        assert!(e.contains("no checkpoint"), "every {every}: {e}");
    }
}

#[test]
fn a_planned_run_passes_as_planned() {
    let dir = tempfile::tempdir().unwrap();
    let c = config(3);
    Trainer::plan(dir.path(), c.clone(), None).unwrap();
    assert_eq!(check(dir.path(), &c).unwrap().state, RunState::Planned);
    fs::write(dir.path().join("config.toml"), "garbage").unwrap();
    let e = err(dir.path(), &c);
    assert!(e.contains("config.toml"), "{e}");
}

#[test]
fn evaluations_by_env_steps_are_checked_against_the_steps_metrics_csv_gives() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(6);
    c.eval_every = 0;
    c.eval_every_steps = 150;
    let mut t = Trainer::create(dir.path(), c.clone(), false, None).unwrap();
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    drop(t);
    let rows = read_metrics(dir.path(), None).unwrap();
    let wanted: Vec<u64> = rows
        .iter()
        .enumerate()
        .filter(|(i, r)| {
            let before = if *i == 0 { 0 } else { rows[i - 1].env_steps };
            r.env_steps / 150 > before / 150
        })
        .map(|(_, r)| r.episode)
        .collect();
    let eval = dir.path().join("eval.csv");
    let text = fs::read_to_string(&eval).unwrap();
    let got: Vec<u64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        wanted.len() >= 2,
        "too few evaluations to check: {wanted:?}"
    );
    assert_eq!(got, wanted);
    check(dir.path(), &c).unwrap();
    // A row dropped, or one evaluated after another episode, is refused.
    let lines: Vec<&str> = text.lines().collect();
    fs::write(&eval, lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    let e = err(dir.path(), &c);
    assert!(e.contains("every 150 env steps"), "{e}");
    let moved = lines[1].replacen(
        &format!("{},", wanted[0]),
        &format!("{},", wanted[0] + 1),
        1,
    );
    fs::write(
        &eval,
        [lines[0], &moved].join("\n") + "\n" + &lines[2..].join("\n") + "\n",
    )
    .unwrap();
    let e = err(dir.path(), &c);
    assert!(
        e.contains("line 2") && e.contains("every 150 env steps"),
        "{e}"
    );
}
