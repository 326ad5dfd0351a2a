//! The learner threads' scheduling priority: below the participants' requests.

/// Puts the thread `tid` back on the normal scheduling policy (see [`yield_to_requests`]);
/// nothing when it is unknown, on other systems, or without the privilege.
pub(super) fn lift_priority(tid: i64) {
    #[cfg(target_os = "linux")]
    if tid > 0 {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: changes only the scheduling policy of one of this process's threads.
        unsafe {
            libc::sched_setscheduler(tid as libc::pid_t, libc::SCHED_OTHER, &param);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = tid;
}

/// Lowers the calling thread's scheduling priority so that participants' requests, which wait
/// on the CPU the learners would otherwise hold whenever they are behind, go first: learning
/// takes what the requests leave. Linux's `SCHED_IDLE` (runs only when nothing else wants the
/// core), or nice 19 where that is refused; elsewhere a no-op.
pub(super) fn yield_to_requests() {
    #[cfg(target_os = "linux")]
    // SAFETY: both calls change only the calling thread's own scheduling.
    unsafe {
        let tid = libc::gettid();
        let param = libc::sched_param { sched_priority: 0 };
        if libc::sched_setscheduler(tid, libc::SCHED_IDLE, &param) != 0
            && libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 19) != 0
        {
            tracing::warn!("could not lower the learner thread's priority");
        }
    }
}
