//! Streamed exports of one study (interactions, participants, their external ids, the paired
//! measures) and the data of its analysis, read row by row so a large study never sits in memory.
//!
//! Bots are left out unless `include_bots`; excluded participants stay in `interactions` and
//! `participants` (flagged) and are left out of `paired` and of the analysis.

pub mod table;

use std::io::Write;

use anyhow::Context;
use futures_util::TryStreamExt;
use sqlx::{AssertSqlSafe, Row, SqliteConnection, SqliteExecutor};

use self::table::{Column, Kind, Table, col};
pub use self::table::{Format, iso8601};
use super::study::StudyRow;
use crate::agents::Method;
use crate::envs::blocks::N_BLOCKS;
use crate::stats::summary::{self, Measure, StudyData};
use crate::study::Game;

/// The two methods under study, as stored.
const METHODS: [&str; 2] = ["rili", "lili"];

/// The four exports of a study, by the names of their files and URLs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Export {
    /// Every interaction, one row each in storage order, with the participant's code, order
    /// and flags and the plan's states and update count; practice rows flagged.
    Interactions,
    /// One row per participant: order, phase, flags, times, interactions done per block and
    /// the measures per method.
    Participants,
    /// The participants' codes next to the ids they came with and their completion codes,
    /// kept apart from the data so the data can be shared without them.
    ParticipantsExternal,
    /// One row per participant with both methods' blocks complete (not excluded): each
    /// measure for RILI and for LILI and the difference RILI − LILI, for a paired test.
    Paired,
}

impl Export {
    /// Every export, in the order `rili export` writes them.
    pub const ALL: [Export; 4] = [
        Self::Interactions,
        Self::Participants,
        Self::ParticipantsExternal,
        Self::Paired,
    ];

    /// The name of its file (without the extension) and of its URL.
    pub fn name(self) -> &'static str {
        match self {
            Self::Interactions => "interactions",
            Self::Participants => "participants",
            Self::ParticipantsExternal => "participants_external",
            Self::Paired => "paired",
        }
    }

    /// The export of this name, or an error naming the four there are.
    pub fn parse(name: &str) -> Result<Export, String> {
        Self::ALL
            .into_iter()
            .find(|e| e.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|e| e.name()).collect();
                let (last, rest) = names.split_last().expect("there are exports");
                format!("no export {name:?}: {} or {last}", rest.join(", "))
            })
    }

    /// Writes this export of `study` to `out`; returns the rows written.
    pub async fn write<'e>(
        self,
        db: impl SqliteExecutor<'e>,
        study: &StudyRow,
        include_bots: bool,
        format: Format,
        out: impl Write,
    ) -> anyhow::Result<u64> {
        let (sql, columns) = match self {
            Self::Interactions => Ok(interactions()),
            Self::Participants => participants(study),
            Self::ParticipantsExternal => Ok(participants_external()),
            Self::Paired => paired(study),
        }?;
        write_rows(
            db,
            sql,
            study,
            include_bots,
            Table::new(out, format, columns)?,
        )
        .await
    }
}

impl std::fmt::Display for Export {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The query and columns of [`Export::Interactions`].
fn interactions() -> (String, Vec<Column>) {
    use Kind::*;
    let columns = [
        ("i.id", col("id", Int)),
        ("p.code", col("participant", Text)),
        ("i.participant_id", col("participant_id", Int)),
        ("i.study_id", col("study_id", Int)),
        ("p.arm", col("arm", Text)),
        ("i.is_bot", col("is_bot", Bool)),
        ("p.excluded", col("excluded", Bool)),
        ("i.block", col("block", Int)),
        ("i.idx", col("idx", Int)),
        ("i.method", col("method", Text)),
        ("i.practice", col("practice", Bool)),
        ("i.choice", col("choice", Float)),
        ("i.reward", col("reward", Float)),
        ("i.rewards", col("rewards", Json)),
        ("i.distance", col("distance", Float)),
        ("i.caught", col("caught", Bool)),
        ("i.upper_half", col("upper_half", Bool)),
        ("i.robot_block", col("robot_block", Int)),
        ("i.human_block", col("human_block", Int)),
        ("i.matched", col("matched", Bool)),
        ("i.updates_at_plan", col("updates_at_plan", Int)),
        ("pl.updates", col("plan_updates", Int)),
        ("pl.states", col("plan_states", Json)),
        ("i.received_ms", col("received", Time)),
        ("i.client_ms", col("client_ms", Int)),
    ];
    let sql = format!(
        "select {} from interaction i join participant p on p.id = i.participant_id \
         left join plan pl on pl.participant_id = i.participant_id and pl.block = i.block and pl.idx = i.idx \
         where i.study_id = ?1 and (?2 or p.is_bot = 0) order by i.id",
        select_list(&columns)
    );
    (sql, columns.into_iter().map(|(_, c)| c).collect())
}

/// The query and columns of [`Export::Participants`] (see [`per_participant_sql`]).
fn participants(study: &StudyRow) -> anyhow::Result<(String, Vec<Column>)> {
    use Kind::*;
    let mut columns = vec![
        col("code", Text),
        col("arm", Text),
        col("phase", Text),
        col("is_bot", Bool),
        col("excluded", Bool),
        col("created", Time),
        col("last_seen", Time),
        col("finished", Time),
        col("practice_done", Int),
        col("block1_done", Int),
        col("block2_done", Int),
    ];
    for m in METHODS {
        columns.push(col(format!("{m}_done"), Int));
    }
    columns.extend(measure_columns(study)?.into_iter().map(|(_, c)| c));
    // The inner query names a time column `{stem}_ms`.
    let names: Vec<String> = columns
        .iter()
        .map(|c| match c.kind {
            Time => format!("{}_ms", c.name),
            _ => c.name.clone(),
        })
        .collect();
    let sql = format!(
        "select {} from ({}) order by id",
        names.join(", "),
        per_participant_sql(study)?
    );
    Ok((sql, columns))
}

/// The query and columns of [`Export::ParticipantsExternal`].
fn participants_external() -> (String, Vec<Column>) {
    let names = [
        "code",
        "prolific_pid",
        "prolific_study_id",
        "prolific_session_id",
        "label",
        "completion_code",
    ];
    let sql = format!(
        "select {} from participant where study_id = ?1 and (?2 or is_bot = 0) order by id",
        names.join(", ")
    );
    let columns = names.iter().map(|n| col(*n, Kind::Text)).collect();
    (sql, columns)
}

/// The query and columns of [`Export::Paired`].
fn paired(study: &StudyRow) -> anyhow::Result<(String, Vec<Column>)> {
    let mut columns = vec![
        col("code", Kind::Text),
        col("arm", Kind::Text),
        col("is_bot", Kind::Bool),
    ];
    let mut select = vec!["code".to_string(), "arm".into(), "is_bot".into()];
    for &m in Measure::of(study.game) {
        let (key, kind) = (m.key(), measure_kind(m));
        columns.extend([
            col(format!("{key}_rili"), kind),
            col(format!("{key}_lili"), kind),
            col(format!("{key}_diff"), kind),
        ]);
        select.extend([
            format!("rili_{key}"),
            format!("lili_{key}"),
            format!("rili_{key} - lili_{key}"),
        ]);
    }
    let sql = format!(
        "select {} from ({}) where {} order by id",
        select.join(", "),
        per_participant_sql(study)?,
        complete(study)
    );
    Ok((sql, columns))
}

/// What the analysis needs: the paired measures of the complete participants, and their
/// interactions folded into per-index means and block counts as they stream by.
pub async fn analysis_data(
    db: &mut SqliteConnection,
    study: &StudyRow,
    include_bots: bool,
) -> anyhow::Result<StudyData> {
    let game = study.game;
    let mut data = StudyData::new(
        &study.slug,
        game,
        study.interactions_per_method,
        include_bots,
    );
    let inner = per_participant_sql(study)?;
    let sql = format!(
        "select * from ({inner}) where {} order by id",
        complete(study)
    );
    let mut rows = query(sql, study, include_bots).fetch(&mut *db);
    while let Some(row) = rows.try_next().await? {
        let mut values = Vec::new();
        for &m in Measure::of(game) {
            let get = |method: &str| -> sqlx::Result<Option<f64>> {
                row.try_get_unchecked(format!("{method}_{}", m.key()).as_str())
            };
            values.push((m, get("rili")?, get("lili")?));
        }
        data.add_participant(&values);
    }
    drop(rows);

    let sql = format!(
        "select method, idx, distance, caught, upper_half, matched, human_block, robot_block \
         from interaction where study_id = ?1 and block > 0 and participant_id in \
         (select id from ({inner}) where {})",
        complete(study)
    );
    let mut rows = query(sql, study, include_bots).fetch(&mut *db);
    while let Some(row) = rows.try_next().await? {
        let method = match row.try_get::<&str, _>(0)? {
            "rili" => Method::Rili,
            "lili" => Method::Lili,
            _ => continue,
        };
        let idx: i64 = row.try_get(1)?;
        let f = |i: usize| row.try_get_unchecked::<Option<f64>, _>(i);
        let values = [
            (Measure::Distance, f(2)?),
            (Measure::TimesCaught, f(3)?),
            (Measure::UpperHalf, f(4)?),
            (Measure::MatchingBlocks, f(5)?),
        ];
        data.add_interaction(method, idx, &values);
        let (human, robot): (Option<i64>, Option<i64>) = (row.try_get(6)?, row.try_get(7)?);
        if let (Some(h), Some(r)) = (human, robot) {
            data.add_blocks(method, h, r);
        }
    }
    Ok(data)
}

/// The per-participant aggregate every export and the analysis read: one row per participant
/// of the study (bots as `?2` says) with `id`, the participant's fields, `practice_done`,
/// `block1_done`, `block2_done`, `{method}_done` and `{method}_{measure}` for both methods
/// (tag: distance = mean final distance, times_caught = count, upper_half = share over
/// [`summary::upper_half_window`]; blocks: matching_blocks = count and the block frequency,
/// `{method}_human_block_{k}` and `{method}_robot_block_{k}`).
fn per_participant_sql(study: &StudyRow) -> anyhow::Result<String> {
    let mut select = vec![
        "p.id, p.code, p.arm, p.phase, p.is_bot, p.excluded, p.created_ms, p.last_seen_ms, p.finished_ms"
            .to_string(),
        "count(case when i.block = 0 then 1 end) as practice_done".into(),
        "count(case when i.block = 1 then 1 end) as block1_done".into(),
        "count(case when i.block = 2 then 1 end) as block2_done".into(),
    ];
    for m in METHODS {
        select.push(format!(
            "count(case when i.block > 0 and i.method = '{m}' then 1 end) as {m}_done"
        ));
    }
    select.extend(
        measure_columns(study)?
            .into_iter()
            .map(|(expr, c)| format!("{expr} as {}", c.name)),
    );
    Ok(format!(
        "select {} from participant p left join interaction i on i.participant_id = p.id \
         where p.study_id = ?1 and (?2 or p.is_bot = 0) group by p.id",
        select.join(", ")
    ))
}

/// The measure columns of [`per_participant_sql`]: SQL aggregate and output column.
fn measure_columns(study: &StudyRow) -> anyhow::Result<Vec<(String, Column)>> {
    let game = study.game;
    let first = *summary::upper_half_window(study.interactions_per_method).start();
    let mut out = Vec::new();
    for m in METHODS {
        // The value of `expr` on this method's interactions, null on the others.
        let of = |expr: &str| format!("case when i.block > 0 and i.method = '{m}' then {expr} end");
        let late = format!("case when i.idx >= {first} then i.upper_half end");
        for &measure in Measure::of(game) {
            let expr = match measure {
                Measure::Distance => format!("avg({})", of("i.distance")),
                Measure::TimesCaught => format!("sum({})", of("i.caught")),
                Measure::UpperHalf => format!("avg({})", of(&late)),
                Measure::MatchingBlocks => format!("sum({})", of("i.matched")),
            };
            out.push((
                expr,
                col(format!("{m}_{}", measure.key()), measure_kind(measure)),
            ));
        }
        if game == Game::Blocks {
            for who in ["human", "robot"] {
                for k in 0..N_BLOCKS {
                    let expr = format!("sum({})", of(&format!("(i.{who}_block = {k})")));
                    out.push((expr, col(format!("{m}_{who}_block_{k}"), Kind::Int)));
                }
            }
        }
    }
    Ok(out)
}

/// Counts are integers, means and shares reals.
fn measure_kind(m: Measure) -> Kind {
    match m {
        Measure::Distance | Measure::UpperHalf => Kind::Float,
        Measure::TimesCaught | Measure::MatchingBlocks => Kind::Int,
    }
}

/// The condition, on [`per_participant_sql`]'s rows, of a complete pair: not excluded, and
/// every interaction of both methods' blocks played.
fn complete(study: &StudyRow) -> String {
    let n = study.interactions_per_method;
    format!("excluded = 0 and rili_done >= {n} and lili_done >= {n}")
}

fn select_list(columns: &[(&str, Column)]) -> String {
    let exprs: Vec<&str> = columns.iter().map(|(e, _)| *e).collect();
    exprs.join(", ")
}

/// A query binding `?1` to the study's id and `?2` to whether bots are included.
fn query(
    sql: String,
    study: &StudyRow,
    include_bots: bool,
) -> sqlx::query::Query<'static, sqlx::Sqlite, sqlx::sqlite::SqliteArguments> {
    sqlx::query(AssertSqlSafe(sql))
        .bind(study.id)
        .bind(include_bots)
}

/// Streams the rows of `sql` into `table`; returns the number written.
async fn write_rows<'e, W: Write>(
    db: impl SqliteExecutor<'e>,
    sql: String,
    study: &StudyRow,
    include_bots: bool,
    mut table: Table<W>,
) -> anyhow::Result<u64> {
    let mut rows = query(sql, study, include_bots).fetch(db);
    while let Some(row) = rows.try_next().await.context("reading the database")? {
        table.write_row(&row)?;
    }
    table.finish()
}
