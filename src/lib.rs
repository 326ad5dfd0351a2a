//! rili: human-robot co-adaptation studies built on RILI (Parekh & Losey).
pub mod agents;
pub mod bots;
pub mod cli;
pub mod db;
pub mod envs;
pub mod sim;
pub mod stats;
pub mod study;
pub mod web;
