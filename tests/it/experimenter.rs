//! The experimenter's commands on real data: a tag and a blocks study played through the real
//! server by bots and people (one dropout each), then `rili export` and `rili analyze` run on
//! the data directory after the server shut down.

mod analyze;
mod export;
mod helpers;

use std::path::{Path, PathBuf};

use serde_json::json;

use helpers::{TestApp, options, query_ids};

/// A data directory with a finished tag and blocks study.
pub struct Studies {
    _dir: tempfile::TempDir,
    pub data_dir: PathBuf,
    /// Tag participants by role.
    pub humans: Vec<String>,
    pub bot_finishers: Vec<String>,
    pub excluded: String,
    pub dropout: String,
    pub labelled: String,
}

/// The label of one person, with what CSV must quote and a spreadsheet would run.
pub const LABEL: &str = "Smith, \"Jo\"";
pub const FORMULA_LABEL: &str = "=1+1";

/// Tag: two people (one plays the practice), three bots finishing (one of them excluded
/// afterwards) and a bot dropping out in block 1. Blocks: three bots finishing, one dropping
/// out at the break.
pub fn play_studies() -> Studies {
    let dir = tempfile::tempdir().unwrap();
    let data_dir = dir.path().to_path_buf();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async move {
        let app = TestApp::spawn_on(options(data_dir.clone())).await;
        let mut s = Studies {
            _dir: dir,
            data_dir: data_dir.clone(),
            humans: Vec::new(),
            bot_finishers: Vec::new(),
            excluded: String::new(),
            dropout: String::new(),
            labelled: String::new(),
        };
        let entries = [
            json!({"label": LABEL}),
            json!({"label": FORMULA_LABEL, "prolific_pid": "PID2", "study_id": "ST", "session_id": "SE"}),
            json!({"bot": true}),
            json!({"bot": true}),
            json!({"bot": true}),
            json!({"bot": true}),
        ];
        for (i, body) in entries.into_iter().enumerate() {
            let p = app.enter("tag", body).await;
            let state = app.start_playing(&p, i == 0).await;
            let pick = 0.5 + 0.7 * i as f64;
            if i == 5 {
                app.play(&p, state, 2, pick).await;
                s.dropout = p.code.clone();
                continue;
            }
            let state = app.play(&p, state, usize::MAX, pick).await;
            assert_eq!(state["phase"], "break");
            let state = app.call(&p, "continue", json!({})).await;
            let state = app.play(&p, state, usize::MAX, pick + 1.0).await;
            assert_eq!(state["phase"], "done");
            match i {
                0 => {
                    s.labelled = p.code.clone();
                    s.humans.push(p.code.clone());
                }
                1 => s.humans.push(p.code.clone()),
                4 => s.excluded = p.code.clone(),
                _ => s.bot_finishers.push(p.code.clone()),
            }
        }
        for i in 0..4 {
            let p = app.enter("blocks", json!({"bot": true})).await;
            let state = app.start_playing(&p, false).await;
            app.play(&p, state, usize::MAX, (i % 5) as f64).await;
            if i == 3 {
                continue;
            }
            let state = app.call(&p, "continue", json!({})).await;
            let state = app.play(&p, state, usize::MAX, ((i + 2) % 5) as f64).await;
            assert_eq!(state["phase"], "done");
        }
        app.stop().await;
        // No admin page yet: exclude a participant in the database, as it will.
        let pool = rili::db::connect(&rili::db::DataDir::new(&data_dir).database())
            .await
            .unwrap();
        sqlx::query("update participant set excluded = 1 where code = ?")
            .bind(&s.excluded)
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
        s
    })
}

impl Studies {
    pub fn dir(&self) -> &str {
        self.data_dir.to_str().unwrap()
    }

    /// Stored interaction ids of a study, optionally of people only.
    pub fn interaction_ids(&self, study: &str, bots: bool) -> Vec<i64> {
        let bots = if bots { "" } else { "and p.is_bot = 0" };
        query_ids(
            &self.data_dir,
            &format!(
                "select i.id from interaction i join participant p on p.id = i.participant_id \
                 join study s on s.id = i.study_id where s.slug = '{study}' {bots} order by i.id"
            ),
        )
    }
}

/// `rili export` into `out`; returns its stdout.
pub fn export(s: &Studies, study: &str, format: &str, out: &Path, bots: bool) -> String {
    let out = out.to_str().unwrap();
    let mut args = vec![
        "export",
        "--data-dir",
        s.dir(),
        "--study",
        study,
        "--format",
        format,
        "--out",
        out,
    ];
    if bots {
        args.push("--include-bots");
    }
    helpers::rili_ok(&args)
}

#[test]
fn a_finished_study_is_exported_and_analyzed_completely() {
    let s = play_studies();
    export::every_stored_interaction_is_exported_exactly_once(&s);
    export::csv_and_json_lines_parse_back_with_the_same_columns(&s);
    export::bots_are_left_out_unless_asked_for(&s);
    export::participants_hold_flags_progress_and_measures_but_not_external_ids(&s);
    export::paired_has_one_row_per_finisher_with_the_differences(&s);
    analyze::analyze_json_has_every_field_with_finite_numbers(&s);
    analyze::the_report_names_the_measures_and_the_convention(&s);
    analyze::a_study_whose_finishers_are_all_bots_has_no_pairs_by_default(&s);
}
