//! End-to-end tests of the `rili` command line, running the real binary.

mod bench;
mod crash;
mod dryrun;
mod experiment;
pub mod helpers;
mod learning;
mod serve;
mod shutdown;
mod simulate;
