//! What can stop a comparison's report: each error names the file or the step, and says
//! whether what the user gave cannot be used (a run folder that is not what it says) or the
//! report itself failed (a file that cannot be written, a picture that cannot be drawn).

use std::path::PathBuf;

use crate::agent::checkpoint::CheckpointError;
use crate::agent::config::{ConfigError, ReadError};
use crate::agent::verify::VerifyError;
use crate::env::EnvError;
use crate::experiment::ExperimentError;
use crate::nn::serialize::SerializeError;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file that could not be read, written or removed.
    #[error("{doing} {}", path.display())]
    Io {
        doing: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A run's file whose content cannot be read (a CSV without a column, a value that is
    /// not a number, a solved test that is not JSON).
    #[error("{}: {what}", path.display())]
    Unreadable { path: PathBuf, what: String },
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A run's config.toml.
    #[error(transparent)]
    RunConfig(#[from] ReadError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Network(#[from] SerializeError),
    #[error(transparent)]
    Verify(#[from] VerifyError),
    /// The comparison's plan (compare.toml) and what it expects of a run.
    #[error(transparent)]
    Plan(#[from] ExperimentError),
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A run that keeps no final actor to test or draw.
    #[error("{}: no final actor (no checkpoint, no actor.safetensors)", .0.display())]
    NoActor(PathBuf),
    /// The curves, a frame or a GIF could not be drawn or encoded.
    #[error("drawing {what}: {message}")]
    Draw { what: String, message: String },
    /// A run's walk drawn into a GIF, and why it failed.
    #[error("rendering {}", path.display())]
    Render {
        path: PathBuf,
        #[source]
        source: Box<ReportError>,
    },
    /// A solved test of a run, and why it failed.
    #[error("solved test of the {tested} of {}", dir.display())]
    SolvedTest {
        tested: &'static str,
        dir: PathBuf,
        #[source]
        source: Box<ReportError>,
    },
    /// Stopped (Ctrl-C) between episodes; what was finished is kept.
    #[error("interrupted while writing the report")]
    Interrupted,
}

impl ReportError {
    /// Whether the folder's files are what stopped the report (exit 2), not the report.
    pub fn is_bad_input(&self) -> bool {
        match self {
            ReportError::Unreadable { .. }
            | ReportError::Config(_)
            | ReportError::RunConfig(_)
            | ReportError::Checkpoint(_)
            | ReportError::Network(_)
            | ReportError::Verify(_)
            | ReportError::NoActor(_) => true,
            ReportError::Plan(e) => e.is_bad_input(),
            ReportError::SolvedTest { source, .. } | ReportError::Render { source, .. } => {
                source.is_bad_input()
            }
            ReportError::Io { .. }
            | ReportError::Env(_)
            | ReportError::Draw { .. }
            | ReportError::Interrupted => false,
        }
    }

    /// `doing path` failed with `source`, as a closure for `map_err`.
    pub(crate) fn io(
        doing: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> ReportError {
        let path = path.into();
        move |source| ReportError::Io {
            doing,
            path,
            source,
        }
    }

    /// Drawing `what` failed, for `map_err` on plotters', resvg's, png's and gif's errors.
    pub(crate) fn draw<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> ReportError + '_ {
        move |e| ReportError::Draw {
            what: what.to_string(),
            message: e.to_string(),
        }
    }
}
