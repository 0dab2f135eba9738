//! walker's integration tests, one module per subject, in one test binary: sixteen binaries
//! each linking the whole crate cost more to build than most of them take to run.
//! `tests/no_alloc.rs` stays a binary of its own, since its counting global allocator would
//! count every other test's allocations too.
//!
//! The tests whose result depends on the physics backend are the ones `scripts/test` runs a
//! second time on Box2D r253 (`--features gym-exact`); `physics_dependent` below names them.

mod common;

mod cli_compare;
mod cli_experiment;
mod cli_init_from;
mod cli_robustness;
mod cli_rollout;
mod cli_train;
mod cli_verify;
mod fidelity;
mod gym_exact;
mod kernels;
mod learner;
mod learning;
mod reliability;
mod slurm;
mod study;
mod torch_parity;
mod torch_sac;
mod torch_update;
