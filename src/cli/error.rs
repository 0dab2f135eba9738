//! Exit codes: 0 success, 1 the run failed, 2 bad usage or bad input.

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

pub fn exit_code(error: &anyhow::Error) -> ExitCode {
    if error
        .chain()
        .any(|cause| cause.downcast_ref::<BadInput>().is_some())
    {
        ExitCode::from(2)
    } else {
        ExitCode::from(1)
    }
}

pub fn report(error: &anyhow::Error) {
    eprintln!("error: {error}");
    for cause in error.chain().skip(1) {
        eprintln!("  caused by: {cause}");
    }
}
