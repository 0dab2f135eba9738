//! The plan a comparison records is the contract its run folders are held to: a missing
//! run is planned again, `--reuse` takes over only the runs of the same plan, a killed
//! comparison or copy leaves nothing that counts, and what cannot train is refused first.

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::{compare, copy_dir, edit, stdout, verify};
use crate::common;
use common::cli::{ok, refused, walker, SMALL};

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
