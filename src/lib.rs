//! rili: human-robot co-adaptation studies built on RILI (Parekh & Losey).
pub mod agents;
pub mod cli;
pub mod envs;
pub mod sim;
