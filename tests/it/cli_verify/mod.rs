//! A comparison folder that cannot lie: `walker verify`, and the same verification inside
//! `compare --resume`, `--status` and the report. The cases, by what they do to a folder:
//! edit it (`edits`), plan, reuse or kill it (`plans`), publish it (`published`); the
//! helpers they share are here.

mod edits;
mod plans;
mod published;

use crate::common;

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};

use common::cli::{walker, SMALL};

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
