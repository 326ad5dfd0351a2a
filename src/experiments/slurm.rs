//! A Slurm job array for a plan: one task per run, each calling `rili experiment run --task`.

use std::path::Path;

use super::plan::Plan;

/// What the job script needs besides the plan.
#[derive(Clone, Debug)]
pub struct Job {
    /// The `rili` binary the tasks run (an absolute path the compute nodes can reach).
    pub binary: String,
    /// The plan's directory (absolute, shared with the compute nodes).
    pub dir: String,
    /// Interactions between checkpoints.
    pub checkpoint_every: u64,
    /// Wall-time limit of each task (`--time`), if any.
    pub time: Option<String>,
    /// Slurm partition, if any.
    pub partition: Option<String>,
    /// Another plan's directory (absolute) whose finished learning the tasks take, if any.
    pub learned_in: Option<String>,
}

/// Quotes `s` for a POSIX shell.
fn quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-=:,+".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The `job.sbatch` text: an array of one task per run of `plan`, each on one core, with the
/// plan's sizes; a task that is started again continues its run from its checkpoint.
pub fn script(plan: &Plan, job: &Job) -> String {
    let s = &plan.sizes;
    let n = plan.runs.len();
    let mut out = String::from("#!/bin/bash\n");
    out += &format!("#SBATCH --job-name=rili-{}\n", plan.experiment);
    out += &format!("#SBATCH --array=0-{}\n", n.saturating_sub(1));
    out += "#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n";
    out += &format!(
        "#SBATCH --output={}\n",
        quote(&format!("{}/slurm/%A_%a.out", job.dir))
    );
    if let Some(t) = &job.time {
        out += &format!("#SBATCH --time={}\n", quote(t));
    }
    if let Some(p) = &job.partition {
        out += &format!("#SBATCH --partition={}\n", quote(p));
    }
    out += "#SBATCH --requeue\n\n";
    out += &format!(
        "# {}: {} runs, one per task (0 to {}), in the order of `rili experiment list {}`:\n",
        plan.experiment,
        n,
        n.saturating_sub(1),
        plan.experiment
    );
    for run in &plan.runs {
        out += &format!("#   task {:>3}: {}\n", run.index, run.id);
    }
    out += "set -euo pipefail\n";
    out += &format!(
        "exec {} experiment run {} --out {} --task \"$SLURM_ARRAY_TASK_ID\" --seeds {} --interactions {} --eval-interactions {} --preset {} --checkpoint-every {} --jobs 1\n",
        quote(&job.binary),
        plan.experiment,
        quote(&job.dir),
        s.seeds,
        s.interactions,
        s.eval_interactions,
        s.preset.name(),
        job.checkpoint_every
    );
    if let Some(source) = &job.learned_in {
        out.pop();
        out += &format!(" --learned-in {}\n", quote(source));
    }
    out
}

/// The command that submits the script.
pub fn submit_line(path: &Path) -> String {
    format!("sbatch {}", quote(&path.display().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::plan::{Experiment, Sizes};

    #[test]
    fn the_script_has_a_task_per_run_with_the_plans_sizes() {
        let sizes = Sizes {
            seeds: 2,
            interactions: 500,
            ..Sizes::paper()
        };
        let plan = Plan::new(Experiment::Coordinate, sizes);
        let job = Job {
            binary: "/opt/rili bin/rili".into(),
            dir: "/scratch/coord".into(),
            checkpoint_every: 100,
            time: Some("02:00:00".into()),
            partition: None,
            learned_in: None,
        };
        let text = script(&plan, &job);
        assert!(text.contains("#SBATCH --array=0-39\n"), "{text}");
        assert!(text.contains("#SBATCH --time=02:00:00\n"));
        assert!(!text.contains("--partition"));
        assert!(text.contains("#   task  39: robot-oracle-s2\n"));
        assert!(text.contains(
            "exec '/opt/rili bin/rili' experiment run coordinate --out /scratch/coord --task \"$SLURM_ARRAY_TASK_ID\" --seeds 2 --interactions 500 --eval-interactions 1000 --preset paper --checkpoint-every 100 --jobs 1\n"
        ));
        assert_eq!(quote("it's"), r"'it'\''s'");

        let reusing = Job {
            learned_in: Some("/scratch/coordinate run".into()),
            ..job
        };
        assert!(
            script(&plan, &reusing).contains(
                "--checkpoint-every 100 --jobs 1 --learned-in '/scratch/coordinate run'\n"
            )
        );
    }
}
