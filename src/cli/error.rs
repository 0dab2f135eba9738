//! Exit codes: 0 success, 1 the run failed, 2 bad usage or bad input; and how errors are
//! printed: one line, each cause once.

use std::process::ExitCode;

/// A flag, value or file the user gave that cannot be used. Exits with code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// `Err(BadInput(format!(...)))` as an `anyhow::Error`.
#[macro_export]
macro_rules! bad_input {
    ($($arg:tt)*) => {
        anyhow::Error::new($crate::cli::error::BadInput(format!($($arg)*)))
    };
}

/// Whether one error says what the user gave cannot be used (Some(true)), that the run
/// failed (Some(false)), or neither (None: look further down the chain). The outermost
/// error that says decides: a checkpoint that cannot be *written* is a failed run even
/// though the error below it is a file error.
fn bad_input(cause: &(dyn std::error::Error + 'static)) -> Option<bool> {
    if cause.downcast_ref::<BadInput>().is_some() {
        return Some(true);
    }
    walker::is_bad_input(cause)
}

pub fn exit_code(error: &anyhow::Error) -> ExitCode {
    match error.chain().find_map(bad_input) {
        Some(true) => ExitCode::from(2),
        _ => ExitCode::from(1),
    }
}

/// The error and its causes on one line, `a: b: c`, leaving out a cause whose text the
/// line already holds (some errors repeat their source's message).
pub fn message(error: &anyhow::Error) -> String {
    walker::one_line(error.as_ref())
}

pub fn report(error: &anyhow::Error) {
    eprintln!("error: {}", message(error));
}

#[cfg(test)]
mod tests {
    use super::*;
    use walker::agent::{checkpoint::CheckpointError, TrainError};

    #[test]
    fn causes_are_joined_once_and_the_outermost_kind_decides_the_exit_code() {
        let io = std::io::Error::new(std::io::ErrorKind::StorageFull, "No space left on device");
        let save = TrainError::Save(CheckpointError::Io {
            path: "run/checkpoint.tmp/replay.safetensors".into(),
            source: io,
        });
        let e = anyhow::Error::new(save);
        assert_eq!(
            message(&e),
            "writing the checkpoint: run/checkpoint.tmp/replay.safetensors: No space left on device"
        );
        assert_eq!(exit_code(&e), ExitCode::from(1));
        let e = anyhow::Error::new(TrainError::NotEmpty("runs/x".into()));
        assert_eq!(exit_code(&e), ExitCode::from(2));
        let e = anyhow::anyhow!("a: b").context("a: b");
        assert_eq!(message(&e), "a: b");
    }
}
