//! The integration tests, one binary: `cargo test --release` runs them all, and
//! `cargo test --release --test it api::` (or `cli::`, `experimenter::`, `stats::`, `browser::`)
//! one area.

mod api;
mod browser;
mod cli;
mod experimenter;
mod poll;
mod stats;
