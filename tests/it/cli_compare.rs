//! `walker compare`, `render`, `bench` and the help texts through the binary.

use crate::common;

use std::fs;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::cli::{checkpointed_episode, ok, refused, walker, SMALL};
use serde_json::Value;

#[test]
fn an_interrupt_during_the_solved_test_stops_promptly_and_resume_finishes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    // A solved test long enough to be under way when the interrupt comes.
    let child = Command::new(assert_cmd::cargo::cargo_bin("walker"))
        .args([
            "compare",
            "td3",
            "--episodes",
            "1",
            "--test-episodes",
            "20000",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .args(SMALL)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let run = out.join("td3-seed0");
    let start = Instant::now();
    while checkpointed_episode(&run) < 1 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    let sent = Instant::now();
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let result = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(
        sent.elapsed() < Duration::from_secs(10),
        "took {:?} to stop",
        sent.elapsed()
    );
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(err.contains("walker compare --resume"), "{err}");
    assert!(!run.join("solved.json").exists() && !out.join("report.md").exists());
    // --resume runs the test; its length is cut in the plan only to keep this test quick.
    let plan = out.join("compare.toml");
    let text = fs::read_to_string(&plan)
        .unwrap()
        .replace("test_episodes = 20000", "test_episodes = 2");
    fs::write(&plan, text).unwrap();
    let resumed = walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    ok(&resumed);
    assert!(run.join("solved.json").exists() && out.join("report.md").exists());
}

#[test]
fn resume_with_episodes_updates_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let base = ["--test-episodes", "1", "--quiet"];
    ok(&walker()
        .args(["compare", "td3", "--episodes", "1", "--out"])
        .arg(&out)
        .args(base)
        .args(SMALL)
        .output()
        .unwrap());
    ok(&walker()
        .args(["compare", "--quiet", "--episodes", "2", "--resume"])
        .arg(&out)
        .output()
        .unwrap());
    let plan = fs::read_to_string(out.join("compare.toml")).unwrap();
    assert!(plan.contains("episodes = 2"), "{plan}");
    assert_eq!(checkpointed_episode(&out.join("td3-seed0")), 2);
}

#[test]
fn a_tiny_comparison_produces_the_report_plots_and_gifs_and_resumes_without_retraining() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let run = walker()
        .args([
            "compare",
            "ddpg",
            "td3",
            "--episodes",
            "2",
            "--seeds",
            "0",
            "--test-episodes",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .args(SMALL)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for name in [
        "report.md",
        "curves.png",
        "curves.svg",
        "walk-ddpg.gif",
        "walk-td3.gif",
        "summary.json",
        "compare.toml",
    ] {
        let p = out.join(name);
        assert!(
            p.is_file() && fs::metadata(&p).unwrap().len() > 50,
            "{name} missing or empty"
        );
    }
    for run in ["ddpg-seed0", "td3-seed0"] {
        let metrics = fs::read_to_string(out.join(run).join("metrics.csv")).unwrap();
        assert_eq!(metrics.lines().count(), 3, "{run}: {metrics}");
        assert!(out.join(run).join("checkpoint/actor.safetensors").is_file());
        assert!(out.join(run).join("solved.json").is_file());
    }
    assert_eq!(&fs::read(out.join("curves.png")).unwrap()[1..4], b"PNG");
    assert_eq!(&fs::read(out.join("walk-td3.gif")).unwrap()[..3], b"GIF");
    let summary: Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["algos"].as_array().unwrap().len(), 2);
    assert_eq!(summary["episodes"], 2);
    let report = fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "| episodes to rolling-100 >= 300 |",
        "solved test",
        "curves.png",
        "walk-td3.gif",
        "## Machine",
        "[agent]",
    ] {
        assert!(report.contains(needle), "report lacks {needle}");
    }

    // A finished comparison resumed: nothing retrained, outputs rebuilt.
    let metrics_before = fs::read(out.join("td3-seed0/metrics.csv")).unwrap();
    fs::remove_file(out.join("report.md")).unwrap();
    let again = walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(out.join("report.md").is_file());
    assert_eq!(
        fs::read(out.join("td3-seed0/metrics.csv")).unwrap(),
        metrics_before
    );

    // An existing output folder is refused and left alone.
    let again = walker()
        .args(["compare", "td3", "--episodes", "1", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    refused(&again, "--out");
    assert_eq!(
        fs::read(out.join("td3-seed0/metrics.csv")).unwrap(),
        metrics_before
    );
}

#[test]
fn each_algorithm_of_a_comparison_takes_its_own_preset() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    ok(&walker()
        .args([
            "compare",
            "td3",
            "sac",
            "--episodes",
            "1",
            "--test-episodes",
            "1",
            "--quiet",
        ])
        .args(["--preset", "corrected", "--preset", "sac=paper", "--out"])
        .arg(&out)
        .args(common::cli::small("sac"))
        .output()
        .unwrap());
    let text = std::fs::read_to_string(out.join("compare.toml")).unwrap();
    let preset_of = |algo: &str| {
        let at = text.find(&format!("[settings.{algo}]\n")).unwrap();
        text[at..].lines().nth(1).unwrap().to_string()
    };
    assert_eq!(preset_of("td3"), "preset = \"corrected\"", "{text}");
    assert_eq!(preset_of("sac"), "preset = \"paper\"", "{text}");
}

#[test]
fn compare_refuses_bad_flags_and_unknown_algorithms() {
    walker()
        .args(["compare", "td3", "ppo", "--episodes", "2"])
        .assert()
        .code(2);
    // A preset for an algorithm not compared, or one an algorithm has no settings in.
    let out = walker()
        .args(["compare", "td3", "--episodes", "2", "--preset", "sac=paper"])
        .output()
        .unwrap();
    refused(&out, "--preset sac=paper: sac is not trained here");
    let out = walker()
        .args([
            "compare",
            "td3",
            "sac",
            "--episodes",
            "2",
            "--preset",
            "corrected",
        ])
        .output()
        .unwrap();
    refused(&out, "preset 'corrected' has no settings for sac");
    walker()
        .args(["compare", "td3", "--episodes", "2", "--seeds", "a,b"])
        .assert()
        .code(2);
    walker()
        .args(["compare", "td3", "--episodes", "2", "--bogus"])
        .assert()
        .code(2);
    walker().args(["compare", "td3"]).assert().code(2);
    let out = walker()
        .args(["compare", "--resume", "/nonexistent/cmp"])
        .output()
        .unwrap();
    refused(&out, "/nonexistent/cmp");
}

#[test]
fn render_writes_gif_png_and_frames() {
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("h.gif");
    walker()
        .args([
            "render",
            "--policy",
            "heuristic",
            "--seed",
            "1",
            "--max-steps",
            "40",
            "--scale",
            "0.5",
            "--out",
        ])
        .arg(&gif)
        .assert()
        .success();
    assert_eq!(&fs::read(&gif).unwrap()[..3], b"GIF");
    let png = dir.path().join("h.png");
    walker()
        .args([
            "render",
            "--policy",
            "zero",
            "--hardcore",
            "--max-steps",
            "10",
            "--out",
        ])
        .arg(&png)
        .assert()
        .success();
    assert_eq!(&fs::read(&png).unwrap()[1..4], b"PNG");
    let frames = dir.path().join("frames/");
    walker()
        .args([
            "render",
            "--policy",
            "heuristic",
            "--max-steps",
            "10",
            "--every",
            "5",
            "--out",
        ])
        .arg(format!("{}/", frames.display()))
        .assert()
        .success();
    let n = fs::read_dir(&frames).unwrap().count();
    assert_eq!(n, 3, "reset frame and every 5th of 10 steps");
    // Existing output, unknown extension, missing checkpoint.
    walker()
        .args([
            "render",
            "--policy",
            "heuristic",
            "--max-steps",
            "5",
            "--out",
        ])
        .arg(&gif)
        .assert()
        .code(2);
    walker()
        .args(["render", "--policy", "heuristic", "--out"])
        .arg(dir.path().join("x.bmp"))
        .assert()
        .code(2);
    walker()
        .args(["render", "--checkpoint", "/nonexistent", "--out"])
        .arg(dir.path().join("y.gif"))
        .assert()
        .code(2);
}

#[test]
fn bench_prints_json_figures() {
    let out = walker()
        .args(["bench", "env", "--steps", "2000", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["env_steps_per_s"].as_f64().unwrap() > 0.0);
    let out = walker()
        .args(["bench", "learner", "--updates", "4", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "td3_ms_per_update",
        "ddpg_ms_per_update",
        "sac_ms_per_update",
        "sac_best_ms_per_update",
        "sac_updates_per_s",
        "sac_best_gflops",
        "sac_peak_gflops",
        "sgemm_gflops",
    ] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key}");
    }
    // The products' count is not timed: SAC's are listed in `agent::bench`'s test.
    let sac_mflop = v["sac_mflop_per_update"].as_f64().unwrap();
    assert_eq!((sac_mflop * 1e6).round(), 548_274_176.0, "{sac_mflop}");
    let fraction = v["td3_fraction_of_peak"].as_f64().unwrap();
    assert!(fraction > 0.0 && fraction.is_finite(), "{fraction}");
    let out = walker()
        .args(["bench", "products", "--iterations", "2", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let lines = String::from_utf8_lossy(&out.stdout);
    // Each product of the study's six layers, on every kernel this CPU has.
    let count = lines.lines().count();
    assert!(count >= 18 && count.is_multiple_of(18), "{lines}");
    for line in lines.lines() {
        let v: Value = serde_json::from_str(line).unwrap();
        for key in ["gflops", "peak_gflops"] {
            assert!(v[key].as_f64().unwrap() > 0.0, "{key} in {line}");
        }
    }
}

#[test]
fn every_help_carries_an_example_and_version_names_the_physics() {
    let top = walker().arg("--help").output().unwrap();
    assert!(String::from_utf8_lossy(&top.stdout).contains("Example: walker"));
    for sub in [
        "compare", "train", "eval", "act", "render", "rollout", "bench",
    ] {
        let out = walker().args([sub, "--help"]).output().unwrap();
        assert!(out.status.success(), "{sub}");
        let help = String::from_utf8_lossy(&out.stdout);
        let example = help
            .lines()
            .find(|l| l.starts_with("Example: "))
            .unwrap_or_default();
        assert!(
            example.contains(&format!("walker {sub}")),
            "{sub} --help lacks an example"
        );
    }
    let v = walker().arg("--version").output().unwrap();
    let text = String::from_utf8_lossy(&v.stdout);
    assert!(text.contains("box2d"), "{text}");
}

#[test]
fn eval_and_render_run_a_committed_actor_file() {
    let dir = tempfile::tempdir().unwrap();
    for (algo, run) in [
        ("td3", "compare-thesis/td3-seed0"),
        ("sac", "compare-td3-sac-3seeds/sac-seed0"),
    ] {
        let actor = format!(
            "{}/scripts/results/{run}/actor.safetensors",
            env!("CARGO_MANIFEST_DIR")
        );
        let out = walker()
            .args([
                "eval",
                "--episodes",
                "1",
                "--json",
                "--algo",
                algo,
                "--actor",
            ])
            .arg(&actor)
            .output()
            .unwrap();
        ok(&out);
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["episodes"], 1, "{algo}");
        // Both actors walk (their solved tests pass): a broken forward pass would fall.
        let mean = v["mean"].as_f64().unwrap();
        assert!(mean > 200.0, "{algo}'s actor scored {mean}");
        let gif = dir.path().join(format!("walk-{algo}.gif"));
        let out = walker()
            .args(["render", "--max-steps", "10", "--algo", algo, "--actor"])
            .arg(&actor)
            .arg("--out")
            .arg(&gif)
            .output()
            .unwrap();
        ok(&out);
        assert!(fs::metadata(&gif).unwrap().len() > 0, "{algo}");
    }
    let out = walker()
        .args(["render", "--out"])
        .arg(dir.path().join("nothing.gif"))
        .output()
        .unwrap();
    refused(&out, "--policy");
}
