//! rili: human-robot co-adaptation studies built on RILI (Parekh & Losey).
pub mod agents;
pub mod bots;
pub mod cli;
pub mod db;
pub mod envs;
pub mod experiments;
pub mod plot;
pub mod rng;
pub mod sim;
pub mod stats;
pub mod study;
pub mod web;

/// Keeps freed memory in the process instead of returning it to the kernel after each
/// learning step.
///
/// One update allocates and frees many tensors of about 0.5 MiB; with glibc's defaults these
/// go back to the kernel (`munmap`, or a trim of the heap) and return as fresh pages, and the
/// page faults took 7% of an update (see the README, Benchmarks). The binary calls
/// this once at start; memory use stays bounded by the largest working set.
pub fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; it is called before any other thread
    // exists, and glibc ignores values it does not accept (returning 0).
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
