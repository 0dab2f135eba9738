//! walker: DDPG and TD3 on BipedalWalker-v3, reproduced from an MSc study.
//!
//! * [`physics`]: the one safe wrapper over Box2D (`box2d-sys`).
//! * [`rng`]: numpy's SeedSequence/PCG64/Generator, bit for bit.
//! * [`env`](mod@env): Gymnasium's BipedalWalker-v3, normal and hardcore.
//! * [`agent`]: TD3 and DDPG runs; [`experiment`]: many runs of a comparison, on this
//!   machine or a Slurm cluster; [`report`]: what the comparison's runs say; [`audit`]:
//!   whether a run or comparison folder is what it says (`walker verify`); [`study`]: a
//!   whole comparison as one library call (plan, folder, engine, report).
//!
//! The `walker` command's flags, output and exit codes live in the binary (`src/cli/`), not
//! here: the library runs studies, the command line only asks for them.

#![deny(unsafe_code)]

pub mod agent;
pub mod audit;
pub mod env;
pub mod experiment;
pub mod files;
pub mod learn;
pub mod nn;
pub mod parallel;
pub mod physics;
pub mod policy;
pub mod report;
pub mod rng;
pub mod stats;
pub mod study;

/// The version, the commit and the physics backend, as `walker --version` prints them and
/// reports record them.
pub const LONG_VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("WALKER_GIT_COMMIT"),
    ", physics ",
    env!("WALKER_PHYSICS_BACKEND"),
    ")"
);

/// An error and its causes on one line, `a: b: c`, leaving out a cause whose text the line
/// already holds (some errors repeat their source's message): how the command prints an
/// error, and how verify quotes one in the file it blames.
pub fn one_line(error: &(dyn std::error::Error + 'static)) -> String {
    let mut line = String::new();
    let mut cause = Some(error);
    while let Some(e) = cause {
        let text = e.to_string();
        if !text.is_empty() && !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        cause = e.source();
    }
    line
}

/// Whether `cause`, one of this library's errors, says that what it was given cannot be used
/// (Some(true): a flag, file or folder; the command exits 2), that the work failed on its
/// way (Some(false)), or neither (None: not one of walker's, look further down its chain).
/// Each error type decides for itself; this is the one place that knows them all.
pub fn is_bad_input(cause: &(dyn std::error::Error + 'static)) -> Option<bool> {
    use agent::{checkpoint::CheckpointError, config::ConfigError, lock::LockError};
    if let Some(e) = cause.downcast_ref::<agent::TrainError>() {
        return Some(e.is_bad_input());
    }
    if let Some(e) = cause.downcast_ref::<experiment::ExperimentError>() {
        return Some(e.is_bad_input());
    }
    if let Some(e) = cause.downcast_ref::<audit::AuditError>() {
        return Some(e.is_bad_input());
    }
    if let Some(e) = cause.downcast_ref::<LockError>() {
        return Some(e.is_bad_input());
    }
    if let Some(e) = cause.downcast_ref::<report::ReportError>() {
        return Some(e.is_bad_input());
    }
    if let Some(e) = cause.downcast_ref::<study::StudyError>() {
        return Some(e.is_bad_input());
    }
    // Read by eval, act and render: a checkpoint or file that cannot be used; a run folder
    // that is not what it says.
    let unusable = cause.downcast_ref::<CheckpointError>().is_some()
        || cause.downcast_ref::<agent::verify::VerifyError>().is_some()
        || cause
            .downcast_ref::<nn::serialize::SerializeError>()
            .is_some()
        || cause.downcast_ref::<ConfigError>().is_some()
        || cause.downcast_ref::<agent::config::ReadError>().is_some()
        || cause
            .downcast_ref::<report::results_table::TableError>()
            .is_some()
        || cause.downcast_ref::<nn::kernel::KernelError>().is_some();
    unusable.then_some(true)
}
