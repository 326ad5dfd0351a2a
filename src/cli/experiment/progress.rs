//! The progress display of `rili experiment run`.

use std::collections::HashMap;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::experiments::run::Event;

/// The progress display of a plan: a bar per active run and one for the plan on a terminal,
/// otherwise a line per run at each tenth and one for the plan at each tenth.
pub(super) struct Display {
    runs: Vec<(String, u64)>,
    state: Mutex<State>,
    bars: Option<(MultiProgress, ProgressBar)>,
    started: Instant,
    plan_total: u64,
}

#[derive(Default)]
struct State {
    /// Interactions each run has reported.
    done: HashMap<usize, u64>,
    /// When each run began in this call, and the interactions it had then.
    began: HashMap<usize, (Instant, u64)>,
    bars: HashMap<usize, ProgressBar>,
    /// Interactions played in this call (skipped and resumed work left out).
    played: u64,
    /// Interactions that were done before this call.
    before: u64,
    plan_tenth: u64,
}

impl Display {
    pub(super) fn new(runs: &[(String, u64)]) -> Self {
        let plan_total = runs.iter().map(|r| r.1).sum();
        let bars =
            std::io::stderr().is_terminal().then(|| {
                let multi = MultiProgress::new();
                let bar = multi.add(ProgressBar::new(plan_total).with_style(
                ProgressStyle::with_template(
                    "plan [{elapsed_precise}] {wide_bar} {pos}/{len} interactions, ETA {eta}",
                )
                .expect("valid template"),
            ));
                (multi, bar)
            });
        Self {
            runs: runs.to_vec(),
            state: Mutex::new(State::default()),
            bars,
            started: Instant::now(),
            plan_total,
        }
    }

    pub(super) fn event(&self, i: usize, e: Event) {
        let mut st = self.state.lock().expect("the display never panics");
        let (id, total) = &self.runs[i];
        match e {
            Event::Skipped => {
                st.before += total;
                if let Some((_, plan_bar)) = &self.bars {
                    plan_bar.set_length(self.plan_total - st.before);
                }
            }
            Event::Progress { done, .. } => {
                let prev = st.done.insert(i, done);
                if prev.is_none() {
                    // The first report of a run: what it had done before this call.
                    st.began.insert(i, (Instant::now(), done));
                    st.before += done;
                    if let Some((multi, plan_bar)) = &self.bars {
                        plan_bar.set_length(self.plan_total - st.before);
                        let bar = multi.insert_before(
                            plan_bar,
                            ProgressBar::new(*total).with_style(
                                ProgressStyle::with_template(
                                    "{prefix:24} [{elapsed_precise}] {wide_bar} {pos}/{len}, ETA {eta}",
                                )
                                .expect("valid template"),
                            ),
                        );
                        bar.set_prefix(id.clone());
                        bar.set_position(done);
                        bar.reset_eta();
                        st.bars.insert(i, bar);
                    }
                    return;
                }
                let prev = prev.unwrap_or(0);
                st.played += done.saturating_sub(prev);
                if let Some((_, plan_bar)) = &self.bars {
                    plan_bar.set_position(st.played);
                    if let Some(bar) = st.bars.get(&i) {
                        bar.set_position(done);
                    }
                } else {
                    let (began, at_start) = st.began[&i];
                    if done * 10 / total.max(&1) > prev * 10 / total.max(&1) {
                        let line =
                            crate::cli::progress_line(id, done, *total, at_start, began.elapsed());
                        eprintln!("rili: {line}");
                    }
                    let left = self.plan_total - st.before;
                    let tenth = st.played * 10 / left.max(1);
                    if tenth > st.plan_tenth {
                        st.plan_tenth = tenth;
                        let line = crate::cli::progress_line(
                            "plan",
                            st.played,
                            left,
                            0,
                            self.started.elapsed(),
                        );
                        eprintln!("rili: {line}");
                    }
                }
            }
            Event::Finished { elapsed_s } => {
                if let Some(bar) = st.bars.remove(&i) {
                    bar.finish_and_clear();
                }
                let msg = format!(
                    "rili: {id} finished ({:.1} min)",
                    Duration::from_secs_f64(elapsed_s).as_secs_f64() / 60.0
                );
                match &self.bars {
                    Some((multi, _)) => {
                        let _ = multi.println(msg);
                    }
                    None => eprintln!("{msg}"),
                }
            }
        }
    }

    pub(super) fn finish(&self) {
        if let Some((_, bar)) = &self.bars {
            bar.finish_and_clear();
        }
    }
}
