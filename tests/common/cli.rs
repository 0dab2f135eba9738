//! Running the `walker` binary and checking how it refuses bad input.

use std::process::Output;

use assert_cmd::Command;

pub fn walker() -> Command {
    Command::cargo_bin("walker").unwrap()
}

/// Bad input exits with 2 and a message naming what was wrong; returns that message.
pub fn refused(out: &Output, needle: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "stderr lacks {needle:?}: {err}");
    err
}
