//! Tallies of a study's interactions for the dashboard, practice left out.

use std::collections::HashMap;

use sqlx::SqliteExecutor;

/// Rows of `(label, method, value)`: one bar per label and robot.
pub type Bars = Vec<(String, String, f64)>;

/// What a robot's curve over the interactions of a block shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Curve {
    /// Tag: the mean final distance.
    Distance,
    /// Blocks: the share of matched blocks.
    Matched,
}

/// What is counted per participant and robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Count {
    /// Tag: the times caught.
    Caught,
    /// Blocks: the blocks matched.
    Matched,
}

/// Whose picks a block frequency counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Picker {
    /// The participants'.
    People,
    /// The robots'.
    Robots,
}

/// Interactions stored per participant id.
pub async fn done_per_participant(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
) -> sqlx::Result<HashMap<i64, i64>> {
    let rows: Vec<(i64, i64)> = sqlx::query_as(
        "select participant_id, count(*) from interaction where study_id = ? and practice = 0 \
         group by participant_id",
    )
    .bind(study_id)
    .fetch_all(db)
    .await?;
    Ok(rows.into_iter().collect())
}

/// `(method, interaction, mean over participants)` of `curve`, by interaction.
pub async fn by_interaction(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
    curve: Curve,
) -> sqlx::Result<Vec<(String, i64, f64)>> {
    let sql = match curve {
        Curve::Distance => {
            "select method, idx, avg(distance) from interaction where study_id = ? and practice = 0 \
             group by method, idx order by idx"
        }
        Curve::Matched => {
            "select method, idx, avg(matched) from interaction where study_id = ? and practice = 0 \
             group by method, idx order by idx"
        }
    };
    sqlx::query_as(sql).bind(study_id).fetch_all(db).await
}

/// `(participant code, method, count)`, participants in the order they entered.
pub async fn per_participant(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
    count: Count,
) -> sqlx::Result<Bars> {
    let sql = match count {
        Count::Caught => {
            "select p.code, i.method, cast(sum(i.caught) as real) from interaction i join participant p \
             on p.id = i.participant_id where i.study_id = ? and i.practice = 0 \
             group by p.code, i.method order by p.id"
        }
        Count::Matched => {
            "select p.code, i.method, cast(sum(i.matched) as real) from interaction i join participant p \
             on p.id = i.participant_id where i.study_id = ? and i.practice = 0 \
             group by p.code, i.method order by p.id"
        }
    };
    sqlx::query_as(sql).bind(study_id).fetch_all(db).await
}

/// Tag: `("last half", method, share)` of hiding places on the upper half among the
/// interactions after the `after`-th of each block.
pub async fn upper_half_after(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
    after: i64,
) -> sqlx::Result<Bars> {
    sqlx::query_as(
        "select 'last half', method, avg(upper_half) from interaction where study_id = ? \
         and practice = 0 and idx > ? group by method",
    )
    .bind(study_id)
    .bind(after)
    .fetch_all(db)
    .await
}

/// Blocks: `("block k", method, picks)` of `picker`'s picks, blocks in order.
pub async fn block_frequency(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
    picker: Picker,
) -> sqlx::Result<Bars> {
    let sql = match picker {
        Picker::People => {
            "select 'block ' || (human_block + 1), method, cast(count(*) as real) from interaction \
             where study_id = ? and practice = 0 group by human_block, method order by human_block"
        }
        Picker::Robots => {
            "select 'block ' || (robot_block + 1), method, cast(count(*) as real) from interaction \
             where study_id = ? and practice = 0 group by robot_block, method order by robot_block"
        }
    };
    sqlx::query_as(sql).bind(study_id).fetch_all(db).await
}

/// A participant's stored `(block, interaction, choice)`, in order, practice left out.
pub async fn choices_of(
    db: impl SqliteExecutor<'_>,
    code: &str,
) -> sqlx::Result<Vec<(i64, i64, f64)>> {
    sqlx::query_as(
        "select i.block, i.idx, i.choice from interaction i join participant p \
         on p.id = i.participant_id where p.code = ? and i.practice = 0 order by i.block, i.idx",
    )
    .bind(code)
    .fetch_all(db)
    .await
}
