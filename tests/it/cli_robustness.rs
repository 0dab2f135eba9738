//! What a run folder survives: two writers at once, signals, kills during start, a full
//! disk, impossible buffers, edited or corrupted files, flags that a resume cannot honour,
//! and what `walker act` is fed. Every case: the right exit code, a message naming the
//! flag, file or value once, and nothing on disk lost.

use crate::common;

use std::fs;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::cli::{
    checkpointed_episode, ok, refused, resume, same, snapshot, train, walker, SMALL,
};

fn spawn_train(out: &Path, episodes: u32, extra: &[&str]) -> Child {
    let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("walker"));
    cmd.args(["train", "td3", "--quiet", "--episodes"])
        .arg(episodes.to_string())
        .arg("--out")
        .arg(out)
        .args(SMALL)
        .args(extra);
    if !extra.contains(&"--checkpoint-every") {
        cmd.args(["--checkpoint-every", "1"]);
    }
    cmd.stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "waited too long for {what}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn signal(child: &Child, sig: &str) {
    let status = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn a_second_writer_is_refused_naming_the_process_that_holds_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let first = spawn_train(&run, 200, &[]);
    wait_for("the first run's checkpoint", || {
        checkpointed_episode(&run) >= 1
    });
    let pid = first.id().to_string();
    // A second fresh run in the same folder, and a resume of it, while the first writes.
    let fresh = train("td3", &run, 3, &["--force"]);
    let err = refused(&fresh, "in use by process");
    assert!(err.contains(&pid), "{err}");
    let err = refused(&resume(&run), &pid);
    assert_eq!(err.matches(run.to_str().unwrap()).count(), 1, "{err}");
    signal(&first, "-TERM");
    let out = first.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1), "SIGTERM: checkpoint, exit 1");
    // Every episode once in metrics.csv.
    let metrics = fs::read_to_string(run.join("metrics.csv")).unwrap();
    let episodes: Vec<u64> = metrics
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(episodes, (1..=episodes.len() as u64).collect::<Vec<_>>());
}

#[test]
fn ctrl_c_sigterm_and_sighup_stop_with_a_checkpoint_that_resume_continues() {
    const EPISODES: u64 = 30;
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight");
    ok(&train("td3", &straight, EPISODES as u32, &[]));
    // The interrupted runs are asked for far more episodes, so the signal always lands
    // mid-run, and the checkpoint interval is 100: only the signal can have written theirs.
    for sig in ["-INT", "-TERM", "-HUP"] {
        let run = dir.path().join(sig);
        let child = spawn_train(&run, 100_000, &["--checkpoint-every", "100"]);
        wait_for("the first episode", || {
            fs::read_to_string(run.join("metrics.csv")).map_or(0, |t| t.lines().count()) >= 2
        });
        signal(&child, sig);
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{sig}: {err}");
        assert!(err.contains("--resume"), "{sig}: {err}");
        let saved = checkpointed_episode(&run);
        assert!(
            (1..EPISODES).contains(&saved),
            "{sig}: {saved} episodes checkpointed"
        );
        let out = walker()
            .args([
                "train",
                "--quiet",
                "--episodes",
                &EPISODES.to_string(),
                "--resume",
            ])
            .arg(&run)
            .output()
            .unwrap();
        ok(&out);
        same(&straight, &run);
    }
}

#[test]
fn kills_during_the_start_of_a_resume_leave_a_resumable_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 2, &[]));
    let before = fs::read(run.join("config.toml")).unwrap();
    // Kill resumes at moments spread over their start (reading the checkpoint, rewriting
    // the CSVs and config.toml): every file stays whole, and the next start clears the
    // temporaries a kill left beside them.
    for k in 0..12u64 {
        let mut child = Command::new(assert_cmd::cargo::cargo_bin("walker"))
            .args(["train", "--quiet", "--episodes", "3", "--resume"])
            .arg(&run)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(2 * k));
        let _ = child.kill();
        let _ = child.wait();
        let config = fs::read(run.join("config.toml")).unwrap();
        assert!(
            config == before || String::from_utf8_lossy(&config).contains("episodes = 3"),
            "config.toml after a kill at {} ms: {:?}",
            2 * k,
            String::from_utf8_lossy(&config)
        );
    }
    let out = walker()
        .args(["train", "--quiet", "--episodes", "3", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    ok(&out);
    assert_eq!(checkpointed_episode(&run), 3);
    let leftovers: Vec<_> = fs::read_dir(&run)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// Overwrites the first value of tensor `name` in a safetensors file with NaN.
fn poison(file: &Path, name: &str) {
    let mut bytes = fs::read(file).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let start = header[name]["data_offsets"][0].as_u64().unwrap() as usize + 8 + n;
    bytes[start..start + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    fs::write(file, bytes).unwrap();
}

#[test]
fn resume_refuses_a_replay_buffer_holding_nan_and_edited_or_truncated_files() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 2, &[]));
    let resume = || {
        walker()
            .args(["train", "--quiet", "--episodes", "3", "--resume"])
            .arg(&run)
            .output()
            .unwrap()
    };
    let pristine = snapshot(&run);
    let restore = || {
        for (p, bytes) in &pristine {
            fs::write(p, bytes).unwrap();
        }
    };
    poison(&run.join("checkpoint/replay.safetensors"), "next_obs");
    let err = refused(&resume(), "replay.safetensors");
    assert!(
        err.contains("'next_obs'") && err.contains("non-finite"),
        "{err}"
    );
    restore();
    // state.json says one env step more than the run made.
    let state = run.join("checkpoint/state.json");
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&state).unwrap()).unwrap();
    v["env_steps"] = (v["env_steps"].as_u64().unwrap() + 1).into();
    fs::write(&state, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let edited = snapshot(&run);
    refused(&resume(), "state.json");
    assert_eq!(snapshot(&run), edited, "a refused resume touches nothing");
    restore();
    // state.json claims one update more than its env steps imply (metrics.csv agrees with
    // it, so only the checkpoint's own counters can tell).
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&state).unwrap()).unwrap();
    v["updates"] = (v["updates"].as_u64().unwrap() + 1).into();
    fs::write(&state, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let err = refused(&resume(), "updates");
    assert!(
        err.contains("state.json") && err.contains("disagree"),
        "{err}"
    );
    restore();
    // metrics.csv lost its last row.
    let metrics = run.join("metrics.csv");
    let text = fs::read_to_string(&metrics).unwrap();
    let cut: Vec<&str> = text.lines().collect();
    fs::write(&metrics, cut[..cut.len() - 1].join("\n") + "\n").unwrap();
    let err = refused(&resume(), "metrics.csv");
    assert!(err.contains("1 episodes") && err.contains("2"), "{err}");
    restore();
    ok(&resume());
}

#[test]
fn an_impossible_replay_buffer_is_refused_before_anything_is_touched() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 1, &[]));
    let before = snapshot(&run);
    for extra in [&["--force"][..], &[]] {
        let mut args = vec!["--set", "buffer_size=1000000000000"];
        args.extend_from_slice(extra);
        let out = train("td3", &run, 1, &args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            snapshot(&run),
            before,
            "--force {extra:?} deleted something"
        );
    }
    let out = train(
        "td3",
        &dir.path().join("new"),
        1,
        &["--set", "buffer_size=1000000000000"],
    );
    let err = refused(&out, "buffer_size");
    assert!(err.contains("bytes"), "{err}");
    assert!(
        !dir.path().join("new").exists(),
        "the refused start left the folder it created"
    );
    let out = walker()
        .args([
            "compare",
            "td3",
            "--episodes",
            "1",
            "--quiet",
            "--force",
            "--out",
        ])
        .arg(&run)
        .args(["--set", "buffer_size=1000000000000"])
        .output()
        .unwrap();
    refused(&out, "buffer_size");
    assert_eq!(snapshot(&run), before, "compare --force deleted something");
}

#[test]
fn resume_refuses_flags_it_cannot_honour() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 1, &[]));
    let before = snapshot(&run);
    for flags in [
        &["--set", "tau=0.1"][..],
        &["--seed", "3"],
        &["--hardcore"],
        &["--preset", "corrected"],
        &["--eval-every", "5"],
    ] {
        let out = walker()
            .args(["train", "--episodes", "2", "--resume"])
            .arg(&run)
            .args(flags)
            .output()
            .unwrap();
        refused(&out, flags[0]);
    }
    // Another algorithm's resume is refused before anything is rewritten.
    let out = walker()
        .args(["train", "ddpg", "--episodes", "5", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    refused(&out, "not ddpg");
    assert_eq!(snapshot(&run), before);
    let out = walker()
        .args(["compare", "--seeds", "3", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    refused(&out, "--seeds");
}

#[test]
fn a_runs_own_config_is_a_valid_config() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 1, &["--set", "tau=0.02"]));
    let again = dir.path().join("again");
    let out = walker()
        .args(["train", "td3", "--quiet", "--episodes", "1", "--config"])
        .arg(run.join("config.toml"))
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    ok(&out);
    let text = fs::read_to_string(again.join("config.toml")).unwrap();
    assert!(text.contains("tau = 0.02"), "{text}");
    // Not a DDPG configuration, though: it says whose it is.
    let out = walker()
        .args(["train", "ddpg", "--episodes", "1", "--config"])
        .arg(run.join("config.toml"))
        .output()
        .unwrap();
    refused(&out, "td3 run");
}

#[test]
fn act_refuses_values_beyond_f32_and_keeps_outputs_aligned_with_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 1, &[]));
    let act = |input: String| {
        walker()
            .args(["act", "--checkpoint"])
            .arg(&run)
            .write_stdin(input)
            .output()
            .unwrap()
    };
    let zeros = serde_json::to_string(&[0.0f64; 24]).unwrap();
    for big in ["1e37", "3.5e38", "1e39", "1e308"] {
        let mut v = vec!["0".to_string(); 24];
        v[5] = big.into();
        let line = format!("[{}]", v.join(","));
        let out = act(format!("{zeros}\n{line}\n"));
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            !stdout.contains("null") && !stdout.contains("NaN"),
            "{big}: {stdout}"
        );
        if big.parse::<f64>().unwrap() > f32::MAX as f64 {
            let err = refused(&out, "stdin line 2");
            assert!(err.contains("observation[5]"), "{err}");
        } else {
            ok(&out);
            assert_eq!(stdout.lines().count(), 2, "{big}");
        }
    }
    // An error quotes the value as written, not its 309 decimal digits.
    let mut v = vec!["0".to_string(); 24];
    v[3] = "1e308".into();
    let err = refused(
        &act(format!("[{}]\n", v.join(","))),
        "observation[3] = 1e308 ",
    );
    assert!(!err.contains("0000000000"), "{err}");
    // Each value finite as f32, but together beyond the network's range (the study's
    // trained actor, 256 wide, sums them past f32's): the action would be NaN,
    // printed as null, so the input is refused instead.
    let actor = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/results/compare-thesis/td3-seed0/actor.safetensors");
    let huge = format!("[{}]", vec!["1e37"; 24].join(","));
    let out = walker()
        .args(["act", "--algo", "td3", "--actor"])
        .arg(&actor)
        .write_stdin(format!("{zeros}\n{huge}\n{zeros}\n"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let err = refused(&out, "stdin line 2");
    assert!(err.contains("not finite"), "{err}");
    assert!(!stdout.contains("null"), "{stdout}");
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    // An empty line is an error naming it, not a skipped output.
    let out = act(format!("{zeros}\n\n{zeros}\n"));
    refused(&out, "stdin line 2");
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 1);
}

#[test]
fn errors_name_each_file_once() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 1, &[]));
    fs::write(run.join("config.toml"), "algo = 7\n").unwrap();
    let out = walker()
        .args(["eval", "--episodes", "1", "--checkpoint"])
        .arg(&run)
        .output()
        .unwrap();
    let err = refused(&out, "config.toml");
    let path = run.join("config.toml").display().to_string();
    assert_eq!(err.matches(&path).count(), 1, "{err}");
}

#[test]
fn a_full_disk_during_a_checkpoint_fails_the_run_and_keeps_the_last_checkpoint() {
    let is_root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout == b"0\n");
    if !is_root {
        println!("skipped: mounting a small tmpfs needs root");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mnt = dir.path().join("small");
    fs::create_dir(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&mnt)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        println!("skipped: this machine does not allow mounting a tmpfs");
        return;
    }
    struct Unmount<'a>(&'a Path);
    impl Drop for Unmount<'_> {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(self.0).status();
        }
    }
    let _guard = Unmount(&mnt);
    let run = mnt.join("run");
    // The replay buffer grows with every episode until two checkpoints no longer fit.
    let out = train("td3", &run, 400, &[]);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(1),
        "a full disk fails the run: {err}"
    );
    assert!(err.contains("No space left on device"), "{err}");
    assert!(err.contains(run.to_str().unwrap()), "{err}");
    assert!(
        !run.join("checkpoint.tmp").exists(),
        "the partial checkpoint stays behind"
    );
    let saved = checkpointed_episode(&run);
    assert!(saved >= 1, "no checkpoint survived");
    // The last checkpoint is whole: eval reads it.
    let out = walker()
        .args(["eval", "--episodes", "1", "--checkpoint"])
        .arg(&run)
        .output()
        .unwrap();
    ok(&out);
}

#[test]
fn seed_counts_beyond_any_study_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let cmp = dir.path().join("cmp");
    let list: Vec<String> = (0..=10_000).map(|s| s.to_string()).collect();
    let list = list.join(",");
    // u64::MAX overflowed the seed list's capacity; 1e9 seeds took 8 GB before a run.
    for seeds in ["18446744073709551615", "1000000000", "10001", &list] {
        let out = walker()
            .args(["compare", "td3", "--episodes", "1", "--quiet", "--seeds"])
            .arg(seeds)
            .arg("--out")
            .arg(&cmp)
            .output()
            .unwrap();
        let err = refused(&out, "--seeds");
        assert!(err.contains("at most 10000 seeds"), "{err}");
        assert!(!cmp.exists());
    }
}

#[test]
fn a_configuration_that_can_never_learn_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // The buffer never holds more than learning_starts (100) transitions: no update ever.
    let out = train("td3", &run, 1, &["--set", "buffer_size=100"]);
    let err = refused(&out, "'buffer_size' = 100");
    assert!(err.contains("'learning_starts' = 100"), "{err}");
    let out = train("td3", &run, 1, &["--set", "learning_starts=5000"]);
    refused(&out, "'learning_starts' = 5000");
    assert!(!run.exists());
    // A comparison's grid point is a configuration too.
    let cmp = dir.path().join("cmp");
    let out = walker()
        .args(["compare", "td3", "--episodes", "1", "--quiet", "--out"])
        .arg(&cmp)
        .args(SMALL)
        .args(["--grid", "learning_starts=100,6000"])
        .output()
        .unwrap();
    refused(&out, "'learning_starts' = 6000");
    assert!(!cmp.exists());
}

#[test]
fn force_starts_over_only_in_a_run_folder() {
    let dir = tempfile::tempdir().unwrap();
    let mine = dir.path().join("mine");
    fs::create_dir(&mine).unwrap();
    fs::write(mine.join("config.toml"), "[td3]\ntau = 0.01\n").unwrap();
    fs::write(mine.join("metrics.csv"), "my,own\n1,2\n").unwrap();
    let before = snapshot(&mine);
    let out = train("td3", &mine, 1, &["--force"]);
    let err = refused(&out, "--force");
    assert!(err.contains(mine.to_str().unwrap()), "{err}");
    assert_eq!(
        snapshot(&mine),
        before,
        "--force wrote over a folder that is no run"
    );
    assert!(
        !mine.join(".walker.lock").exists(),
        "the refusal left a lock file"
    );
    // A run is started over.
    let run = dir.path().join("run");
    ok(&train("td3", &run, 2, &[]));
    ok(&train("td3", &run, 1, &["--force"]));
    assert_eq!(checkpointed_episode(&run), 1);
}

#[test]
fn a_refused_start_leaves_no_folder_or_lock_behind() {
    let dir = tempfile::tempdir().unwrap();
    let t4 = dir.path().join("t4");
    let out = train("td3", &t4, 1, &["--init-from", "/nonexistent/notarun"]);
    refused(&out, "notarun");
    assert!(!t4.exists(), "the refused start left {}", t4.display());
    // Parents it created go too; an existing folder of the user's keeps only its files.
    let deep = dir.path().join("a/b/c");
    refused(
        &train("td3", &deep, 1, &["--init-from", "/nonexistent/notarun"]),
        "notarun",
    );
    assert!(!dir.path().join("a").exists());
    let mine = dir.path().join("mine");
    fs::create_dir(&mine).unwrap();
    fs::write(mine.join("notes.txt"), "mine").unwrap();
    refused(&train("td3", &mine, 1, &[]), "not empty");
    let names: Vec<_> = fs::read_dir(&mine)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["notes.txt"]);
}

#[test]
fn a_lock_path_that_is_a_symlink_or_a_folder_is_refused_as_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 1, &[]));
    let target = dir.path().join("elsewhere.txt");
    fs::write(&target, "keep").unwrap();
    let lock = run.join(".walker.lock");
    fs::remove_file(&lock).unwrap();
    std::os::unix::fs::symlink(&target, &lock).unwrap();
    let err = refused(&resume(&run), ".walker.lock");
    assert!(err.contains("not a regular file"), "{err}");
    assert_eq!(fs::read_to_string(&target).unwrap(), "keep");
    fs::remove_file(&lock).unwrap();
    fs::create_dir(&lock).unwrap();
    refused(&resume(&run), ".walker.lock");
}

#[test]
fn config_files_apply_bare_fields_and_name_unknown_ones() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("my.toml");
    // Bare fields for every algorithm, [td3] on top for TD3.
    fs::write(&file, "gamma = 0.9\n[td3]\ntau = 0.01\n").unwrap();
    for algo in ["td3", "ddpg"] {
        let run = dir.path().join(algo);
        ok(&train(algo, &run, 1, &["--config", file.to_str().unwrap()]));
        let text = fs::read_to_string(run.join("config.toml")).unwrap();
        assert!(text.contains("gamma = 0.9"), "{algo}: {text}");
    }
    for text in ["gamam = 0.9\n[td3]\ntau = 0.01\n", "[ddpg]\ngamam = 0.9\n"] {
        fs::write(&file, text).unwrap();
        let run = dir.path().join("typo");
        let out = train("td3", &run, 1, &["--config", file.to_str().unwrap()]);
        let err = refused(&out, "'gamam'");
        assert!(err.contains(file.to_str().unwrap()), "{err}");
        assert!(!run.exists());
    }
}

#[test]
fn a_checkpoint_swap_that_fails_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&train("td3", &run, 1, &[]));
    // A file where the swap puts the previous checkpoint aside: the swap cannot finish.
    fs::write(run.join("checkpoint.old"), "in the way").unwrap();
    let out = walker()
        .args(["train", "--quiet", "--episodes", "2", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("checkpoint.old"), "{err}");
    assert!(
        !run.join("checkpoint.tmp").exists(),
        "checkpoint.tmp left behind"
    );
    assert_eq!(checkpointed_episode(&run), 1, "the last checkpoint is kept");
}

#[test]
fn compare_status_and_dry_run_end_quietly_on_a_closed_pipe_and_fail_on_a_full_disk() {
    let dir = tempfile::tempdir().unwrap();
    let cmp = dir.path().join("cmp");
    fs::create_dir(&cmp).unwrap();
    fs::write(
        cmp.join("compare.toml"),
        "algos = [\"td3\"]\nseeds = [0, 1, 2]\nepisodes = 5\ntest_episodes = 2\ntest_seed = 1000\n",
    )
    .unwrap();
    let planned = dir.path().join("planned");
    let commands: [Vec<&std::ffi::OsStr>; 2] = [
        vec!["compare".as_ref(), "--status".as_ref(), cmp.as_os_str()],
        vec![
            "compare".as_ref(),
            "td3".as_ref(),
            "--episodes".as_ref(),
            "1".as_ref(),
            "--engine".as_ref(),
            "slurm".as_ref(),
            "--dry-run".as_ref(),
            "--out".as_ref(),
            planned.as_os_str(),
        ],
    ];
    for args in &commands {
        let run = |stdout: Stdio| {
            Command::new(assert_cmd::cargo::cargo_bin("walker"))
                .args(args)
                .stdout(stdout)
                .output()
                .unwrap()
        };
        // `| head -0`: the reader is gone before anything is written.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = run(writer.into());
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{args:?} into a closed pipe: {err}"
        );
        assert!(err.is_empty(), "{args:?}: {err}");
        let full = fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = run(full.into());
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(1), "{args:?} into /dev/full: {err}");
        assert!(
            err.contains("standard output") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    assert!(!planned.exists(), "--dry-run wrote its folder");
}

#[test]
fn render_force_into_a_frames_folder_replaces_the_old_frames() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    let render = |max_steps: &str, force: bool| {
        let mut cmd = walker();
        cmd.args([
            "render", "--policy", "zero", "--scale", "0.2", "--every", "2",
        ])
        .args(["--max-steps", max_steps, "--out"])
        .arg(format!("{}/", frames.display()));
        if force {
            cmd.arg("--force");
        }
        cmd.output().unwrap()
    };
    let pngs = || {
        let mut names: Vec<String> = fs::read_dir(&frames)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".png"))
            .collect();
        names.sort();
        names
    };
    ok(&render("30", false));
    assert_eq!(pngs().len(), 16);
    fs::write(frames.join("notes.txt"), "mine").unwrap();
    ok(&render("8", true));
    let expected: Vec<String> = (0..5).map(|i| format!("frame-{i:05}.png")).collect();
    assert_eq!(pngs(), expected, "frames of the earlier render are left");
    assert!(
        frames.join("notes.txt").is_file(),
        "a file render never writes was removed"
    );
}
