//! A study through the library, without the command line: a two-seed comparison planned as a
//! value, made in a folder, trained in this process, reported; and the same study through
//! `walker compare` gives the same bits.

use crate::common;

use std::fs;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use common::cli::{ok, walker, SMALL};
use walker::agent::{AgentConfig, Algo, Preset, RunSettings};
use walker::experiment::plan::GridAxis;
use walker::experiment::ComparePlan;
use walker::study::{InProcess, Study, StudyError};

/// A small TD3 study of `seeds`, `episodes` each: the thesis preset at 32-32 (`SMALL`).
pub fn plan(seeds: Vec<u64>, episodes: u64) -> ComparePlan {
    let overrides: Vec<String> = SMALL.chunks(2).map(|pair| pair[1].to_string()).collect();
    let agent = AgentConfig::preset(Preset::Thesis, Algo::Td3)
        .with_overrides(&overrides)
        .unwrap();
    let settings = RunSettings {
        preset: Preset::Thesis,
        hardcore: false,
        eval_every: 0,
        eval_every_steps: 0,
        eval_episodes: 10,
        checkpoint_every: 1,
        max_env_steps: 0,
        agent,
    };
    ComparePlan {
        algos: vec![Algo::Td3],
        seeds,
        episodes,
        pretrain_episodes: 0,
        test_episodes: 2,
        test_seed: 1000,
        grid: Vec::new(),
        settings: [("td3".to_string(), settings)].into_iter().collect(),
        reused: Default::default(),
    }
}

/// Each of `files` of each of `runs` the same bytes in both comparisons.
fn same_files(ours: &Path, theirs: &Path, runs: &[&str], files: &[&str]) {
    for run in runs {
        for file in files {
            let (a, b) = (ours.join(run).join(file), theirs.join(run).join(file));
            assert_eq!(
                fs::read(&a).unwrap(),
                fs::read(&b).unwrap(),
                "{} differs",
                Path::new(run).join(file).display()
            );
        }
    }
}

#[test]
fn a_two_seed_study_runs_through_the_library_as_through_the_command() {
    let dir = tempfile::tempdir().unwrap();
    let ours = dir.path().join("api");
    let stop = AtomicBool::new(false);
    let (study, reused) = Study::create(&ours, plan(vec![0, 1], 2), false, &[]).unwrap();
    assert!(reused.is_empty());
    assert_eq!(study.episodes_done(), (0, 4));
    let outcome = study
        .train(&InProcess { interrupt: &stop }, &mut |_| {})
        .unwrap();
    assert!(
        outcome.failures.is_empty() && !outcome.interrupted,
        "{outcome:?}"
    );
    assert_eq!(study.episodes_done(), (4, 4));
    assert!(study.status().iter().all(|(_, s)| s.is_complete()));
    study.report(&|_| {}, &stop).unwrap();
    for file in ["report.md", "summary.json", "curves.png"] {
        assert!(ours.join(file).is_file(), "no {file}");
    }
    drop(study);
    ok(&walker().arg("verify").arg(&ours).output().unwrap());

    // The command trains the same plan into the same bits, each run its own process.
    let theirs = dir.path().join("cli");
    ok(&walker()
        .args([
            "compare",
            "td3",
            "--seeds",
            "2",
            "--episodes",
            "2",
            "--test-episodes",
            "2",
        ])
        .args(["--checkpoint-every", "1", "--quiet", "--out"])
        .arg(&theirs)
        .args(SMALL)
        .output()
        .unwrap());
    same_files(
        &ours,
        &theirs,
        &["td3-seed0", "td3-seed1"],
        &["config.toml", "metrics.csv", "eval.csv", "solved.json"],
    );

    // Going on: more episodes, never fewer; the folder is held while a study is open.
    let study = Study::resume(&ours, Some(3)).unwrap();
    assert!(matches!(
        Study::resume(&ours, None),
        Err(StudyError::Lock(_))
    ));
    study
        .train(&InProcess { interrupt: &stop }, &mut |_| {})
        .unwrap();
    assert_eq!(study.episodes_done(), (6, 6));
    drop(study);
    assert!(matches!(
        Study::resume(&ours, Some(2)),
        Err(StudyError::FewerEpisodes {
            done: 3,
            asked: 2,
            ..
        })
    ));
}

/// The study's protocol through the library: a pretraining run, then the measured run from
/// its final networks, each chain in order; the same bits as `walker compare`'s processes.
#[test]
fn a_pretrained_study_runs_its_chains_in_process_as_the_command_does() {
    let dir = tempfile::tempdir().unwrap();
    let ours = dir.path().join("api");
    let stop = AtomicBool::new(false);
    let mut protocol = plan(vec![0], 2);
    protocol.pretrain_episodes = 2;
    let (study, _) = Study::create(&ours, protocol, false, &[]).unwrap();
    let outcome = study
        .train(&InProcess { interrupt: &stop }, &mut |_| {})
        .unwrap();
    assert!(outcome.failures.is_empty(), "{outcome:?}");
    assert_eq!(study.episodes_done(), (4, 4));
    drop(study);
    let theirs = dir.path().join("cli");
    ok(&walker()
        .args([
            "compare",
            "td3",
            "--episodes",
            "2",
            "--pretrain-episodes",
            "2",
        ])
        .args([
            "--test-episodes",
            "2",
            "--checkpoint-every",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(&theirs)
        .args(SMALL)
        .output()
        .unwrap());
    same_files(
        &ours,
        &theirs,
        &["td3-seed0-pretrain", "td3-seed0"],
        &["config.toml", "metrics.csv"],
    );
    let measured = fs::read_to_string(ours.join("td3-seed0/config.toml")).unwrap();
    assert!(measured.contains("[init_from]"), "{measured}");
}

#[test]
fn a_plan_that_cannot_be_a_study_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    let mut bad = plan(vec![0], 1);
    let axis = |values: &[&str]| GridAxis {
        field: "tau".into(),
        values: values.iter().map(|v| v.to_string()).collect(),
    };
    bad.grid = vec![axis(&["0.01", "0.02"]), axis(&["0.03"])];
    assert!(matches!(
        Study::create(&out, bad, false, &[]),
        Err(StudyError::GridFieldTwice(f)) if f == "tau"
    ));
    // A folder that holds something is started over only when asked, and only if it is a
    // comparison's: nothing deleted, not even a lock file written, when refused.
    let other = dir.path().join("other");
    fs::create_dir_all(&other).unwrap();
    fs::write(other.join("notes.txt"), "mine").unwrap();
    assert!(matches!(
        Study::create(&other, plan(vec![0], 1), false, &[]),
        Err(StudyError::NotEmpty(_))
    ));
    assert!(matches!(
        Study::create(&other, plan(vec![0], 1), true, &[]),
        Err(StudyError::NotAStudy(_))
    ));
    let left: Vec<_> = fs::read_dir(&other)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, vec![std::ffi::OsString::from("notes.txt")]);
    let missing = dir.path().join("no-such-comparison");
    assert!(matches!(
        Study::create(&out, plan(vec![0], 1), false, &[missing.as_path()]),
        Err(StudyError::NotASource(p)) if p == missing
    ));
    assert!(!out.exists(), "a refused study wrote {}", out.display());
}
