//! A comparison folder that cannot lie: `walker verify`, and the same verification inside
//! `compare --resume`, `--status` and the report. Each case edits a real folder the way a
//! hand or a bug would, and each edit is refused naming the file.

use crate::common;

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::cli::{ok, refused, walker, SMALL};

/// A finished comparison of TD3 (3 episodes, solved test of 2) in `out`.
fn compare(out: &Path, extra: &[&str]) -> std::process::Output {
    walker()
        .args([
            "compare",
            "td3",
            "--episodes",
            "3",
            "--test-episodes",
            "2",
            "--checkpoint-every",
            "1",
            "--eval-every",
            "1",
            "--eval-episodes",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .args(SMALL)
        .args(extra)
        .output()
        .unwrap()
}

fn verify(dir: &Path, extra: &[&str]) -> std::process::Output {
    walker()
        .arg("verify")
        .arg(dir)
        .args(extra)
        .output()
        .unwrap()
}

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `cp -r`: a folder copied whole, as a reviewer copies a published one.
fn copy_dir(from: &Path, to: &Path) {
    let cp = Command::new("cp")
        .arg("-r")
        .arg(from)
        .arg(to)
        .status()
        .unwrap();
    assert!(cp.success(), "cp -r {} {}", from.display(), to.display());
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = fs::read_to_string(path).unwrap();
    fs::write(path, f(text)).unwrap();
}

#[test]
fn a_finished_comparison_verifies_with_its_summary_and_replays_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let cmp = dir.path().join("cmp");
    ok(&compare(&cmp, &[]));
    let out = verify(&cmp, &["--replay", "2"]);
    ok(&out);
    let text = stdout(&out);
    assert!(
        text.contains("td3 seed 0") && text.contains("finished, 3 episodes"),
        "{text}"
    );
    assert!(
        text.contains("first 2 episodes replayed byte for byte"),
        "{text}"
    );
    assert!(
        text.contains("summary.json:") && text.contains("every label and setting, equal"),
        "{text}"
    );
    assert!(text.contains("ok  report.md: its "), "{text}");
    ok(&verify(&cmp.join("td3-seed0"), &[]));

    // A figure of summary.json edited: named, exit 2.
    let summary = cmp.join("summary.json");
    let original = fs::read_to_string(&summary).unwrap();
    let v: serde_json::Value = serde_json::from_str(&original).unwrap();
    let mean = v["algos"][0]["seeds"][0]["test_mean"].as_f64().unwrap();
    edit(&summary, |t| {
        t.replacen(&format!("\"test_mean\": {mean}"), "\"test_mean\": 310.5", 1)
    });
    assert_ne!(
        fs::read_to_string(&summary).unwrap(),
        original,
        "the edit took"
    );
    let err = refused(&verify(&cmp, &[]), "summary.json");
    assert!(err.contains("test_mean is 310.5"), "{err}");
    fs::write(&summary, &original).unwrap();
    // A figure renamed (so no longer compared) is refused too.
    edit(&summary, |t| {
        t.replacen("\"solved_seeds\"", "\"solved_seedz\"", 1)
    });
    refused(&verify(&cmp, &[]), "solved_seedz");
    fs::write(&summary, &original).unwrap();
    // Text is the runs' too: a swapped label, a verdict or a setting written by hand, a
    // field taken out.
    let v: serde_json::Value = serde_json::from_str(&original).unwrap();
    let verdict = v["verdict"].as_str().unwrap().to_string();
    let config = v["configs"][0][1].as_str().unwrap().to_string();
    let solved_seeds = v["algos"][0]["solved_seeds"].as_u64().unwrap();
    for (what, from, to) in [
        (
            "algos[0].group",
            "\"group\": \"TD3\"".to_string(),
            "\"group\": \"DDPG\"".to_string(),
        ),
        (
            "verdict",
            serde_json::to_string(&verdict).unwrap(),
            "\"TD3 solved the task in every seed.\"".to_string(),
        ),
        (
            "configs[0][1]",
            serde_json::to_string(&config).unwrap(),
            serde_json::to_string(&config.replace("tau = ", "tau = 0.5 # ")).unwrap(),
        ),
    ] {
        assert!(
            original.contains(&from),
            "{what}: {from} not in summary.json"
        );
        edit(&summary, |t| t.replacen(&from, &to, 1));
        let err = refused(&verify(&cmp, &[]), "summary.json");
        assert!(err.contains(what), "{what}: {err}");
        fs::write(&summary, &original).unwrap();
    }
    // A field taken out: refused, unless walker added it after its first published
    // comparisons; then it reads as an older walker's summary, whose report.md is not
    // compared, and the closing line says so; a text it writes otherwise is named beside it.
    edit(&summary, |t| {
        t.replacen(&format!("\"solved_seeds\": {solved_seeds},"), "", 1)
    });
    let err = refused(&verify(&cmp, &[]), "summary.json");
    assert!(err.contains("algos[0].solved_seeds is missing"), "{err}");
    fs::write(&summary, &original).unwrap();
    assert!(original.contains("\"max_env_steps\": 0,"));
    edit(&summary, |t| {
        t.replacen("\"max_env_steps\": 0,", "", 1).replacen(
            "\"group\": \"TD3\"",
            "\"group\": \"DDPG\"",
            1,
        )
    });
    let out = verify(&cmp, &[]);
    ok(&out);
    let text = stdout(&out);
    assert!(
        text.contains("lacks 1 field this walker writes (max_env_steps)")
            && text.contains("1 of them written otherwise (algos[0].group is \"DDPG\"")
            && text
                .lines()
                .last()
                .unwrap()
                .ends_with("report.md not compared (an older walker's))"),
        "{text}"
    );
    fs::write(&summary, &original).unwrap();
    // report.md is rebuilt and compared whole: a line written by hand is named.
    let report = cmp.join("report.md");
    let report_text = fs::read_to_string(&report).unwrap();
    edit(&report, |t| {
        t.replacen("\n\n", "\n\nEvery seed SOLVED.\n\n", 1)
    });
    let err = refused(&verify(&cmp, &[]), "report.md");
    assert!(err.contains("\"Every seed SOLVED.\""), "{err}");
    fs::write(&report, format!("{report_text}Every seed SOLVED.\n")).unwrap();
    let err = refused(&verify(&cmp, &[]), "report.md");
    assert!(err.contains("past the end"), "{err}");
    // A report interrupted before report.md: said, not refused.
    fs::remove_file(&report).unwrap();
    let out = verify(&cmp, &[]);
    ok(&out);
    assert!(
        stdout(&out).contains("report.md: not written yet"),
        "{}",
        stdout(&out)
    );
    // A report.md with no summary.json to check it against: refused.
    fs::write(&report, &report_text).unwrap();
    fs::remove_file(&summary).unwrap();
    let err = refused(&verify(&cmp, &[]), "summary.json");
    assert!(
        err.contains("missing, so report.md cannot be checked"),
        "{err}"
    );
    fs::write(&summary, &original).unwrap();
    // Bytes that are not text: bad input with a reason, not a failed run.
    fs::write(&summary, [0xff, 0xfe, 0x00, 0x9c, 0x01]).unwrap();
    let err = refused(&verify(&cmp, &[]), "summary.json");
    assert!(err.contains("line 1"), "no reason given: {err}");
    fs::write(&summary, &original).unwrap();

    // Its published copy (no checkpoints): verified and replayed from its files alone.
    let published = dir.path().join("published");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/publish_results.sh");
    let status = Command::new("bash")
        .arg(&script)
        .arg(&cmp)
        .arg(&published)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let out = verify(&published, &["--replay", "3"]);
    ok(&out);
    assert!(
        stdout(&out).contains("(published copy)"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn a_hand_edited_run_is_never_reported() {
    let dir = tempfile::tempdir().unwrap();
    let cmp = dir.path().join("cmp");
    ok(&compare(&cmp, &[]));
    let run = cmp.join("td3-seed0");
    let metrics = run.join("metrics.csv");
    let kept = fs::read_to_string(&metrics).unwrap();
    // A line appended: more episodes than the checkpoint.
    let last: Vec<String> = kept
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let steps: u64 = last[1].parse::<u64>().unwrap() + 10;
    edit(&metrics, |t| {
        format!("{t}4,{steps},500,10,{},{},,,\n", last[4], last[5])
    });
    let err = refused(
        &walker()
            .args(["compare", "--quiet", "--resume"])
            .arg(&cmp)
            .output()
            .unwrap(),
        "metrics.csv",
    );
    assert!(!err.contains("panicked"), "{err}");
    refused(&verify(&cmp, &[]), "metrics.csv");
    let status = walker()
        .args(["compare", "--status"])
        .arg(&cmp)
        .output()
        .unwrap();
    ok(&status);
    assert!(stdout(&status).contains("invalid: "), "{}", stdout(&status));
    fs::write(&metrics, &kept).unwrap();

    // state.json claiming the stop rule ended the run.
    let state = run.join("checkpoint/state.json");
    let kept_state = fs::read_to_string(&state).unwrap();
    edit(&state, |t| {
        t.replace("\"stopped\": false", "\"stopped\": true")
    });
    refused(&verify(&cmp, &[]), "state.json");
    refused(
        &walker()
            .args(["train", "--quiet", "--resume"])
            .arg(&run)
            .output()
            .unwrap(),
        "stop rule",
    );
    // Random bytes in state.json: refused with the parser's reason, the file named once.
    fs::write(&state, [0xff, 0xfe, 0x00, 0x9c, 0x01]).unwrap();
    let err = refused(&verify(&cmp, &[]), "state.json");
    assert!(err.contains("line 1"), "no reason given: {err}");
    assert_eq!(err.matches("state.json").count(), 1, "{err}");
    fs::write(&state, &kept_state).unwrap();

    // config.toml of another seed than the plan's.
    let config = run.join("config.toml");
    let kept_config = fs::read_to_string(&config).unwrap();
    edit(&config, |t| t.replace("seed = 0", "seed = 1"));
    refused(&verify(&cmp, &[]), "seed 1, planned as seed 0");
    fs::write(&config, &kept_config).unwrap();

    // Garbage where a finished run's files were: invalid, not "missing" or "planned".
    fs::write(&config, "{").unwrap();
    let status = walker()
        .args(["compare", "--status"])
        .arg(&cmp)
        .output()
        .unwrap();
    assert!(stdout(&status).contains("invalid: "), "{}", stdout(&status));
    fs::write(&config, &kept_config).unwrap();

    // A repeated seed in the plan.
    let plan = cmp.join("compare.toml");
    let kept_plan = fs::read_to_string(&plan).unwrap();
    edit(&plan, |t| t.replace("seeds = [0]", "seeds = [0, 0]"));
    refused(&verify(&cmp, &[]), "seed 0 is listed twice");
    fs::write(&plan, &kept_plan).unwrap();
    ok(&verify(&cmp, &[]));
}

#[test]
fn a_solved_test_of_another_plan_is_run_again() {
    let dir = tempfile::tempdir().unwrap();
    let cmp = dir.path().join("cmp");
    ok(&compare(&cmp, &[]));
    let plan = cmp.join("compare.toml");
    edit(&plan, |t| {
        t.replace("test_episodes = 2", "test_episodes = 3")
            .replace("test_seed = 1000", "test_seed = 7")
    });
    // What a killed report left half-written is cleared at the next start.
    let leftover = cmp.join(".report.md.tmp-12345");
    fs::write(&leftover, "half").unwrap();
    ok(&walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&cmp)
        .output()
        .unwrap());
    assert!(
        !leftover.exists(),
        "a killed report's temporary is still there"
    );
    let solved: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(cmp.join("td3-seed0/solved.json")).unwrap())
            .unwrap();
    assert_eq!(solved["seed"], 7);
    assert_eq!(solved["returns"].as_array().unwrap().len(), 3);
    ok(&verify(&cmp, &[]));
}

#[test]
fn a_missing_run_folder_is_planned_again_and_trains_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let cmp = dir.path().join("cmp");
    ok(&compare(&cmp, &[]));
    let run = cmp.join("td3-seed0");
    let before = fs::read(run.join("metrics.csv")).unwrap();
    fs::remove_dir_all(&run).unwrap();
    ok(&walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&cmp)
        .output()
        .unwrap());
    assert_eq!(fs::read(run.join("metrics.csv")).unwrap(), before);
    ok(&verify(&cmp, &[]));
}

#[test]
fn reuse_takes_over_the_same_runs_and_refuses_other_ones() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("first");
    ok(&compare(&first, &[]));
    // Published (no checkpoints), then taken over by a comparison of the same plan: it
    // trains nothing and reports the same figures.
    let published = dir.path().join("published");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/publish_results.sh");
    assert!(Command::new("bash")
        .arg(&script)
        .arg(&first)
        .arg(&published)
        .stdout(Stdio::null())
        .status()
        .unwrap()
        .success());
    // A published copy cannot train further: refused before anything in it is rewritten.
    let plan_before = fs::read(published.join("compare.toml")).unwrap();
    let more = walker()
        .args(["compare", "--quiet", "--episodes", "5", "--resume"])
        .arg(&published)
        .output()
        .unwrap();
    refused(&more, "a published copy");
    assert_eq!(
        fs::read(published.join("compare.toml")).unwrap(),
        plan_before
    );
    assert!(!published.join("td3-seed0").join(".walker.lock").exists());
    let second = dir.path().join("second");
    let arg = format!("--reuse={}", published.display());
    ok(&compare(&second, &[&arg]));
    assert_eq!(
        fs::read(second.join("td3-seed0/metrics.csv")).unwrap(),
        fs::read(first.join("td3-seed0/metrics.csv")).unwrap()
    );
    let plan = fs::read_to_string(second.join("compare.toml")).unwrap();
    assert!(plan.contains("[reused]"), "{plan}");
    ok(&verify(&second, &[]));
    // Other settings than the reused run's: refused, naming the setting.
    let third = dir.path().join("third");
    let arg = format!("--reuse={}", first.display());
    let err = refused(&compare(&third, &[&arg, "--set", "tau=0.01"]), "--reuse");
    assert!(err.contains("agent.tau"), "{err}");
    // All or nothing: the refused comparison leaves no folder behind.
    assert!(
        !third.exists(),
        "the refused reuse left {}",
        third.display()
    );
    // A source that is not a comparison (a typo) is refused before anything is written.
    let fourth = dir.path().join("fourth");
    let missing = dir.path().join("no-such-comparison");
    let arg = format!("--reuse={}", missing.display());
    let err = refused(&compare(&fourth, &[&arg]), "no-such-comparison");
    assert!(err.contains("no compare.toml"), "{err}");
    assert!(
        !fourth.exists(),
        "the refused comparison left {}",
        fourth.display()
    );
}

#[test]
fn a_killed_comparison_leaves_no_training_behind() {
    let dir = tempfile::tempdir().unwrap();
    let cmp = dir.path().join("cmp");
    let mut child = Command::new(assert_cmd::cargo::cargo_bin("walker"))
        .args([
            "compare",
            "td3",
            "--episodes",
            "100000",
            "--jobs",
            "1",
            "--checkpoint-every",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(&cmp)
        .args(SMALL)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let metrics = cmp.join("td3-seed0/metrics.csv");
    let started = Instant::now();
    while fs::read_to_string(&metrics).map_or(0, |t| t.lines().count()) < 2 {
        assert!(started.elapsed() < Duration::from_secs(120), "no episode");
        std::thread::sleep(Duration::from_millis(100));
    }
    child.kill().unwrap(); // SIGKILL: no handler runs in the comparison
    child.wait().unwrap();
    let started = Instant::now();
    loop {
        let status = walker()
            .args(["compare", "--status"])
            .arg(&cmp)
            .output()
            .unwrap();
        let text = stdout(&status);
        if !text.contains("running") {
            assert!(text.contains("interrupted (checkpointed"), "{text}");
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the run still trains after its comparison was killed: {text}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn a_grid_value_that_cannot_be_allocated_is_refused_before_anything_trains() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let result = walker()
        .args(["compare", "td3", "--episodes", "1", "--quiet", "--grid"])
        .arg("buffer_size=99999999999,5000")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    refused(&result, "--grid buffer_size=99999999999");
    assert!(
        !out.exists(),
        "a refused comparison wrote {}",
        out.display()
    );
}

#[test]
fn init_from_is_recorded_absolute_and_must_be_finished_and_free() {
    let dir = tempfile::tempdir().unwrap();
    let train = |args: &[&str]| {
        walker()
            .current_dir(dir.path())
            .args(["train", "td3", "--quiet", "--checkpoint-every", "1"])
            .args(SMALL)
            .args(args)
            .output()
            .unwrap()
    };
    ok(&train(&["--episodes", "2", "--out", "src"]));
    ok(&train(&[
        "--episodes",
        "1",
        "--init-from",
        "src",
        "--out",
        "dst",
    ]));
    let config = fs::read_to_string(dir.path().join("dst/config.toml")).unwrap();
    let source = fs::canonicalize(dir.path().join("src/checkpoint")).unwrap();
    assert!(
        config.contains(&format!("checkpoint = \"{}\"", source.display())),
        "the source is not recorded absolute: {config}"
    );
    // Resumed from another folder, the record still finds its source.
    ok(&walker()
        .args(["train", "--quiet", "--episodes", "2", "--resume"])
        .arg(dir.path().join("dst"))
        .output()
        .unwrap());
    // A source still training (its lock held) is refused.
    let lock = fs::File::open(dir.path().join("src/.walker.lock")).unwrap();
    lock.lock().unwrap();
    refused(
        &train(&["--episodes", "1", "--init-from", "src", "--out", "d2"]),
        "src",
    );
    lock.unlock().unwrap();
    // An unfinished source (2 of 5 episodes): refused.
    let src_config = dir.path().join("src/config.toml");
    edit(&src_config, |t| {
        t.replace("\nepisodes = 2\n", "\nepisodes = 5\n")
    });
    let err = refused(
        &train(&["--episodes", "1", "--init-from", "src", "--out", "d3"]),
        "src",
    );
    assert!(err.contains("has not finished"), "{err}");
}

/// The README's results table is, character for character, what `walker table` prints from
/// the published folders its opening marker names: a figure in the README that the files do
/// not give fails here.
#[test]
fn the_readmes_results_table_is_what_the_published_summaries_give() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = fs::read_to_string(root.join("README.md")).unwrap();
    let (begin, end) = ("<!-- walker table ", "<!-- end of walker table -->");
    let start = readme
        .find(begin)
        .expect("README.md has no '<!-- walker table DIR... -->' marker");
    let marker = &readme[start + begin.len()..];
    let folders: Vec<&str> = marker[..marker.find("-->").unwrap()]
        .split_whitespace()
        .collect();
    assert!(!folders.is_empty(), "the marker names no folder");
    let body = start + readme[start..].find('\n').unwrap() + 1;
    let stop = readme
        .find(end)
        .expect("README.md's results table has no end marker");
    let out = walker()
        .current_dir(root)
        .arg("table")
        .args(&folders)
        .output()
        .unwrap();
    ok(&out);
    let printed = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        &readme[body..stop],
        printed,
        "README.md's results table differs from `walker table {}` (bash scripts/readme_table.sh rewrites it)",
        folders.join(" ")
    );
}

#[test]
fn table_refuses_a_folder_without_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = walker().arg("table").arg(dir.path()).output().unwrap();
    refused(&out, "summary.json");
}

/// A published copy of a Slurm comparison keeps its `slurm/` files, whose job ids belong to
/// the cluster that made it: `--status` shows its runs from their folders and never asks this
/// machine's Slurm (here one that cannot even be configured) about them.
#[test]
fn status_of_a_published_slurm_copy_never_asks_the_queue() {
    let published =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-thesis-5seeds");
    assert!(
        published.join("slurm/jobs.tsv").is_file(),
        "the published study was made with Slurm"
    );
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy");
    copy_dir(&published, &copy);
    let out = walker()
        .args(["compare", "--status"])
        .arg(&copy)
        .env("SLURM_CONF", dir.path().join("no-such-slurm.conf"))
        .output()
        .unwrap();
    ok(&out);
    let text = stdout(&out);
    assert_eq!(text.matches("done (").count(), 10, "{text}");
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("squeue"),
        "{out:?}"
    );
    // Going on with it is refused as a published copy before anything Slurm-specific is
    // looked at (its path, here with a space no #SBATCH line takes; the queue).
    let spaced = dir.path().join("a copy");
    copy_dir(&published, &spaced);
    let err = refused(
        &walker()
            .args(["compare", "--quiet", "--resume"])
            .arg(&spaced)
            .env("SLURM_CONF", dir.path().join("no-such-slurm.conf"))
            .output()
            .unwrap(),
        "a published copy of a comparison",
    );
    assert!(!err.contains("squeue") && !err.contains("sinfo"), "{err}");
}

/// `solved.json`'s returns moved by `by`, its summary recomputed to match, as a forger would.
fn forge_returns(path: &Path, by: f64) {
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(path).unwrap()).unwrap();
    let returns: Vec<f64> = v["returns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_f64().unwrap() + by)
        .collect();
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    v["returns"] = serde_json::json!(returns);
    v["mean"] = serde_json::json!(mean);
    v["std"] = serde_json::json!(std);
    v["min"] = serde_json::json!(returns.iter().copied().fold(f64::INFINITY, f64::min));
    v["max"] = serde_json::json!(returns.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    v["solved"] = serde_json::json!(mean >= 300.0);
    fs::write(path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

#[test]
fn a_retest_ties_each_solved_test_to_the_actor_it_names() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    ok(&compare(&out, &["--seeds", "2"]));
    let v = verify(&out, &["--retest", "2"]);
    ok(&v);
    assert!(
        stdout(&v).contains("solved tests' first 2 episodes played again, the same returns"),
        "{}",
        stdout(&v)
    );

    // Returns raised by hand, the summary made to match, summary.json gone: the files agree
    // with each other, and only playing the test again shows the actor never scored so.
    let forged = dir.path().join("forged");
    copy_dir(&out, &forged);
    forge_returns(&forged.join("td3-seed0/solved.json"), 440.0);
    fs::remove_file(forged.join("summary.json")).unwrap();
    fs::remove_file(forged.join("report.md")).unwrap();
    ok(&verify(&forged, &[]));
    let e = refused(
        &verify(&forged, &["--retest", "1"]),
        "td3-seed0/solved.json",
    );
    assert!(
        e.contains("episode 1 of the test") && e.contains("the final actor returns"),
        "{e}"
    );

    // Final actors swapped between the seeds after their tests: the checkpoint's state.json
    // names the networks it saved, so plain verify refuses, and so does the report.
    let swapped = dir.path().join("swapped");
    copy_dir(&out, &swapped);
    let swap = |a: &Path, b: &Path| {
        let (bytes_a, bytes_b) = (fs::read(a).unwrap(), fs::read(b).unwrap());
        assert_ne!(bytes_a, bytes_b);
        fs::write(a, bytes_b).unwrap();
        fs::write(b, bytes_a).unwrap();
    };
    swap(
        &swapped.join("td3-seed0/checkpoint/actor.safetensors"),
        &swapped.join("td3-seed1/checkpoint/actor.safetensors"),
    );
    let e = refused(
        &verify(&swapped, &[]),
        "td3-seed0/checkpoint/actor.safetensors",
    );
    assert!(e.contains("state.json records"), "{e}");
    fs::remove_file(swapped.join("summary.json")).unwrap();
    fs::remove_file(swapped.join("report.md")).unwrap();
    refused(
        &walker()
            .args(["compare", "--quiet", "--resume"])
            .arg(&swapped)
            .output()
            .unwrap(),
        "td3-seed0/checkpoint/actor.safetensors",
    );

    // In a copy published without checkpoints, each solved test names its actor's SHA-256.
    let published = dir.path().join("published");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/publish_results.sh");
    let status = Command::new("bash")
        .arg(&script)
        .arg(&out)
        .arg(&published)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    ok(&verify(&published, &[]));
    // A copy published without a final actor keeps its test (nothing to tie it to).
    let without = dir.path().join("without-actor");
    copy_dir(&published, &without);
    fs::remove_file(without.join("td3-seed0/actor.safetensors")).unwrap();
    let v = verify(&without, &[]);
    ok(&v);
    assert!(
        stdout(&v).contains("published without its final actor"),
        "{}",
        stdout(&v)
    );
    swap(
        &published.join("td3-seed0/actor.safetensors"),
        &published.join("td3-seed1/actor.safetensors"),
    );
    let e = refused(&verify(&published, &[]), "td3-seed0/solved.json");
    assert!(e.contains("the test of another actor"), "{e}");

    // Seed 1's actor and its own solved test copied over seed 0's: every file agrees with
    // every other, the test replays (it is that actor's), and only retraining seed 0 whole
    // shows that its config.toml does not train this actor.
    let forged = dir.path().join("forged-whole");
    let status = Command::new("bash")
        .arg(&script)
        .arg(&out)
        .arg(&forged)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    for file in ["actor.safetensors", "solved.json"] {
        fs::copy(
            forged.join("td3-seed1").join(file),
            forged.join("td3-seed0").join(file),
        )
        .unwrap();
    }
    // A published copy without its summary is refused; the forger writes summary.json and
    // report.md again from the forged files, through a new comparison that reuses them.
    fs::remove_file(forged.join("summary.json")).unwrap();
    fs::remove_file(forged.join("report.md")).unwrap();
    let e = refused(&verify(&forged, &[]), "summary.json");
    assert!(e.contains("missing from a published copy"), "{e}");
    let regen = dir.path().join("regen");
    ok(&compare(
        &regen,
        &["--seeds", "2", "--reuse", forged.to_str().unwrap()],
    ));
    for file in ["summary.json", "report.md"] {
        fs::copy(regen.join(file), forged.join(file)).unwrap();
    }
    ok(&verify(&forged, &["--replay", "2", "--retest", "2"]));
    let e = refused(
        &verify(&forged, &["--replay", "all"]),
        "td3-seed0/actor.safetensors",
    );
    assert!(e.contains("retrained whole from config.toml"), "{e}");
    let v = verify(&published_whole(&out, dir.path()), &["--replay", "all"]);
    ok(&v);
    assert!(
        stdout(&v)
            .contains("all 3 episodes replayed byte for byte, and 2 actor files the same bits"),
        "{}",
        stdout(&v)
    );
}

/// `out` published afresh under `root`.
fn published_whole(out: &Path, root: &Path) -> std::path::PathBuf {
    let dest = root.join("published-whole");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/publish_results.sh");
    let status = Command::new("bash")
        .arg(&script)
        .arg(out)
        .arg(&dest)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    dest
}

/// Lock files under `dir`, which a command that wrote nothing never leaves.
fn lock_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == ".walker.lock") {
                found.push(p);
            }
        }
    }
    found
}

#[test]
fn a_published_copy_is_written_by_no_command() {
    let published =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-thesis-protocol-td3");
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy");
    copy_dir(&published, &copy);
    let before = common::cli::snapshot(&copy);
    let run = copy.join("td3-seed0");
    let attempts: Vec<(Vec<&str>, &Path, &str)> = vec![
        (vec!["compare", "--quiet", "--resume"], &copy, "--resume"),
        (
            vec!["compare", "--quiet", "--episodes", "600", "--resume"],
            &copy,
            "--resume",
        ),
        (
            vec![
                "compare",
                "td3",
                "--quiet",
                "--episodes",
                "3",
                "--force",
                "--out",
            ],
            &copy,
            "--force",
        ),
        (
            vec![
                "train",
                "td3",
                "--quiet",
                "--episodes",
                "2",
                "--force",
                "--out",
            ],
            &run,
            "--force",
        ),
        (
            vec!["train", "--quiet", "--episodes", "9999", "--resume"],
            &run,
            "--resume",
        ),
    ];
    for (args, target, flag) in attempts {
        let out = walker().args(&args).arg(target).output().unwrap();
        let e = refused(&out, "a published copy");
        assert!(e.contains(flag), "{args:?}: {e}");
        assert!(
            common::cli::snapshot(&copy) == before,
            "{args:?} changed the copy"
        );
        assert_eq!(
            lock_files(&copy),
            Vec::<std::path::PathBuf>::new(),
            "{args:?}"
        );
    }
    ok(&verify(&copy, &[]));
}

#[test]
fn every_unreadable_file_is_bad_input_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    ok(&compare(&out, &[]));
    // Bytes that are neither UTF-8 nor JSON nor TOML nor safetensors.
    let garbage: Vec<u8> = (0..200u32).map(|i| (i * 151 % 256) as u8 | 0x80).collect();
    for (file, reason) in [
        ("summary.json", "expected value"),
        ("compare.toml", "valid UTF-8"),
        ("td3-seed0/config.toml", "valid UTF-8"),
        ("td3-seed0/metrics.csv", "valid UTF-8"),
        ("td3-seed0/eval.csv", "valid UTF-8"),
        ("td3-seed0/timing.csv", "valid UTF-8"),
        ("td3-seed0/solved.json", "expected value"),
        ("td3-seed0/checkpoint/state.json", "expected value"),
        (
            "td3-seed0/checkpoint/actor.safetensors",
            "not a valid safetensors file",
        ),
        (
            "td3-seed0/best-actor.safetensors",
            "not a valid safetensors file",
        ),
    ] {
        let copy = dir.path().join("copy");
        let _ = fs::remove_dir_all(&copy);
        copy_dir(&out, &copy);
        fs::write(copy.join(file), &garbage).unwrap();
        let e = refused(&verify(&copy, &[]), file);
        assert!(e.contains(reason), "{file}: {e}");
        if file != "summary.json" {
            // Resuming reads the same files and refuses the same way, planning nothing over.
            let resumed = walker()
                .args(["compare", "--quiet", "--resume"])
                .arg(&copy)
                .output()
                .unwrap();
            let e = refused(&resumed, file);
            assert!(e.contains(reason), "--resume, {file}: {e}");
        }
    }
}

#[test]
fn the_plan_is_the_contract_every_run_folder_and_one_physics() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    ok(&compare(&out, &["--seeds", "2"]));
    let fresh = |name: &str| {
        let copy = dir.path().join(name);
        copy_dir(&out, &copy);
        copy
    };
    // A run's folder the plan does not name.
    let extra = fresh("extra");
    copy_dir(&extra.join("td3-seed1"), &extra.join("td3-seed4"));
    let e = refused(&verify(&extra, &[]), "td3-seed4");
    assert!(e.contains("does not plan"), "{e}");
    // Seed 0's folder copied as seed 1's, its config.toml's seed edited to match: the files
    // agree with each other and with the plan, but two seeds never train the same bytes.
    let cloned = fresh("cloned");
    fs::remove_dir_all(cloned.join("td3-seed1")).unwrap();
    copy_dir(&cloned.join("td3-seed0"), &cloned.join("td3-seed1"));
    edit(&cloned.join("td3-seed1/config.toml"), |t| {
        t.replacen("seed = 0", "seed = 1", 1)
    });
    fs::remove_file(cloned.join("summary.json")).unwrap();
    fs::remove_file(cloned.join("report.md")).unwrap();
    let e = refused(&verify(&cloned, &[]), "td3-seed1/metrics.csv");
    assert!(e.contains("the same bytes as td3 seed 0's"), "{e}");
    // One run's physics edited: not one comparison.
    let mixed = fresh("mixed");
    edit(&mixed.join("td3-seed1/config.toml"), |t| {
        t.replacen("physics = \"", "physics = \"box2d 9.9 ", 1)
    });
    let e = refused(&verify(&mixed, &[]), "td3-seed1/config.toml");
    assert!(e.contains("share one physics"), "{e}");
    // Every run's physics edited: nothing can be replayed here, and the last line says so.
    // (The report, which quotes a run's config.toml, is left out: it would differ.)
    let other = fresh("other");
    for seed in [0, 1] {
        edit(&other.join(format!("td3-seed{seed}/config.toml")), |t| {
            t.replacen("physics = \"", "physics = \"box2d 9.9 ", 1)
        });
    }
    let e = refused(&verify(&other, &[]), "summary.json");
    assert!(e.contains("configs[0][1]: line 10 is"), "{e}");
    fs::remove_file(other.join("summary.json")).unwrap();
    fs::remove_file(other.join("report.md")).unwrap();
    let v = verify(&other, &["--replay", "1", "--retest", "1"]);
    ok(&v);
    let last = stdout(&v).lines().last().unwrap().to_string();
    assert!(
        last.ends_with("verified (2 runs; 2 not replayed; 2 not retested)"),
        "{last}"
    );
    // A grid field that is no config field's name (it names the run folders).
    let grid = dir.path().join("grid");
    ok(&compare(&grid, &["--grid", "tau=0.005,0.01"]));
    edit(&grid.join("compare.toml"), |t| {
        t.replace("field = \"tau\"", "field = \"/../../tau\"")
    });
    let e = refused(&verify(&grid, &[]), "compare.toml");
    assert!(e.contains("'/../../tau' is not a config field"), "{e}");
}

#[test]
fn a_reuse_killed_mid_copy_counts_only_the_copies_its_plan_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("source");
    ok(&compare(&source, &["--seeds", "2"]));
    let target = dir.path().join("target");
    ok(&compare(
        &target,
        &["--seeds", "2", "--reuse", source.to_str().unwrap()],
    ));
    let plan = fs::read_to_string(target.join("compare.toml")).unwrap();
    assert!(plan.contains("[reused]"), "{plan}");
    // As a kill between the plan's write and the renames leaves it: the copy aside, the run's
    // folder only planned. The next start moves the copy in (its wall times are the source's:
    // nothing trained again).
    let (run, aside) = (target.join("td3-seed0"), target.join(".td3-seed0.reuse"));
    fs::rename(&run, &aside).unwrap();
    fs::create_dir(&run).unwrap();
    fs::copy(aside.join("config.toml"), run.join("config.toml")).unwrap();
    fs::remove_file(target.join("summary.json")).unwrap();
    fs::remove_file(target.join("report.md")).unwrap();
    ok(&walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&target)
        .output()
        .unwrap());
    assert!(!aside.exists());
    let timing = |d: &Path| fs::read(d.join("td3-seed0/timing.csv")).unwrap();
    assert_eq!(
        timing(&target),
        timing(&source),
        "the copy was not moved in"
    );
    ok(&verify(&target, &[]));
    // A copy aside that the plan does not record (killed before the plan was written) never
    // counts: it is removed, and the run trains here.
    let unrecorded = dir.path().join("unrecorded");
    ok(&compare(&unrecorded, &["--seeds", "2"]));
    let aside = unrecorded.join(".td3-seed1.reuse");
    copy_dir(&source.join("td3-seed1"), &aside);
    ok(&walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&unrecorded)
        .output()
        .unwrap());
    assert!(!aside.exists());
    assert!(!fs::read_to_string(unrecorded.join("compare.toml"))
        .unwrap()
        .contains("[reused]"));
}

/// Reading apart from validating: a run whose config.toml breaks a rule of today's walker
/// (as a run configured before the rule was added would) still verifies, with a note that
/// names the rule; what would train with it again, a replay or a resume, refuses it.
#[test]
fn a_run_that_breaks_a_newer_rule_still_verifies_and_never_trains_again() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    ok(&common::cli::train("td3", &run, 2, &[]));
    let config = run.join("config.toml");
    edit(&config, |t| {
        assert!(t.contains("tau = 0.005\n"), "{t}");
        t.replace("tau = 0.005\n", "tau = 5.0\n")
    });
    let out = verify(&run, &[]);
    ok(&out);
    let text = stdout(&out);
    assert!(
        text.contains("config field 'tau' = 5: must lie in (0, 1]")
            && text.contains("cannot be replayed or resumed here"),
        "{text}"
    );
    refused(&verify(&run, &["--replay", "1"]), "tau");
    refused(
        &walker()
            .args(["train", "--quiet", "--episodes", "3", "--resume"])
            .arg(&run)
            .output()
            .unwrap(),
        "tau",
    );
    // The report of a comparison reads such a run too: `walker eval` of its checkpoint.
    ok(&walker()
        .args(["eval", "--episodes", "1", "--checkpoint"])
        .arg(&run)
        .output()
        .unwrap());
}

/// SAC learns only after 10,000 random steps, past the three episodes `--replay 3` retrains:
/// `--replay-learning 2` replays a published SAC run on through its second episode that
/// learned (its 19th episode crosses step 10,000, its 20th ends at 11,046: 1,046 updates)
/// byte for byte, so that a change to the products or to the update that moves one bit of
/// SAC's training fails here and in CI (`--replay-learning 1` on every published folder),
/// not only in a new study. (About 12 s: 1,046 updates of batch 256.)
#[test]
fn a_published_sac_run_replays_byte_for_byte_through_its_first_updates() {
    let run = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/results/compare-td3-sac-3seeds/sac-seed0");
    let metrics = fs::read_to_string(run.join("metrics.csv")).unwrap();
    let learning: Vec<&str> = metrics
        .lines()
        .skip(1)
        .take(20)
        .filter(|row| !row.split(',').nth(6).unwrap_or("").is_empty())
        .collect();
    assert_eq!(
        learning.len(),
        2,
        "episodes 19 and 20 have updates: {learning:?}"
    );
    let out = verify(&run, &["--replay", "3", "--replay-learning", "2"]);
    ok(&out);
    assert!(
        stdout(&out).contains("first 20 episodes (2 of them learning) replayed byte for byte"),
        "{}",
        stdout(&out)
    );
}
