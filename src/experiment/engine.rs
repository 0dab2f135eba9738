//! What every engine is: it trains a study's runs that are not complete, chain by chain (a
//! pretraining run before its measured run), and tells whoever shows progress as runs
//! start, advance and end. The local engine runs each as a `walker train` process
//! ([`super::local::LocalEngine`]), the in-process one trains them here, one at a time
//! ([`super::in_process::InProcess`]).

use std::path::Path;

use super::{ComparePlan, ExperimentError, RunSpec};

pub trait Engine {
    /// Trains every run of `plan` in `dir` that is not complete.
    fn train(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        events: &mut dyn FnMut(Event<'_>),
    ) -> Result<Outcome, ExperimentError>;
}

/// What an engine tells whoever shows progress.
pub enum Event<'a> {
    /// `run` (episodes `of`) started at episode `done`.
    Started {
        run: &'a RunSpec,
        done: u64,
        of: u64,
    },
    /// `run` has written `done` episodes.
    Progress { run: &'a RunSpec, done: u64 },
    /// `run` ended: complete, interrupted (checkpoint saved) or failed.
    Ended { run: &'a RunSpec, how: Ended },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    Complete,
    Interrupted,
    Failed,
}

/// How an engine's work ended.
#[derive(Debug)]
pub struct Outcome {
    /// Interrupted before every run completed (checkpoints saved).
    pub interrupted: bool,
    /// Runs that failed, each with its log's end; their chains stopped there.
    pub failures: Vec<ExperimentError>,
}
