//! Integration tests of the study server: the real router on a loopback port, a temporary
//! SQLite file, real burn agents (small ones, where the point is the mechanics).

mod admin;
mod bad_input;
mod bots;
mod flow;
mod headers;
pub mod helpers;
mod lockstep;
mod overload;
mod participation;
mod restart;
