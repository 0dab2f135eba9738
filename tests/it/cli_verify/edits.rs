//! Each case edits a real comparison folder the way a hand or a bug would (a run's files,
//! a solved test's returns, a file made unreadable, a rule added since), and each edit is
//! refused naming the file; a finished comparison verifies and replays byte for byte.

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};

use super::{compare, copy_dir, edit, published_whole, stdout, verify};
use crate::common;
use common::cli::{ok, refused, walker};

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
