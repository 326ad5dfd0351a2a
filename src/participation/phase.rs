//! Moving a participant through the phases: consent, the instructions, the break, the end.

use super::secret::completion_code;
use super::{FlowError, Participation};
use crate::db::interaction;
use crate::db::now_ms;
use crate::db::participant::{self, ParticipantRow};
use crate::study::{Arm, Phase};

/// Moves a participant to `next`, assigning the order of the robots on entering block 1 and a
/// completion code on finishing, in one transaction.
async fn advance(flow: &Participation, p: &ParticipantRow, next: Phase) -> Result<(), FlowError> {
    let code = p.code.clone();
    let p = p.clone();
    flow.writer
        .run(move |c| {
            Box::pin(async move {
                let mut tx = crate::db::begin_write(c).await?;
                advance_in(&mut tx, &p, next).await?;
                tx.commit().await
            })
        })
        .await?;
    flow.participants.forget(&code);
    Ok(())
}

/// [`advance`] inside a transaction the caller commits.
pub(super) async fn advance_in(
    tx: &mut sqlx::SqliteConnection,
    p: &ParticipantRow,
    next: Phase,
) -> sqlx::Result<()> {
    if next == Phase::Block1 && p.arm.is_none() {
        let (finished, playing) = participant::arm_counts(&mut *tx, p.study_id, now_ms()).await?;
        participant::set_arm(&mut *tx, p.id, Arm::next(finished, playing)).await?;
    }
    let code = next.is_final().then(completion_code);
    participant::set_phase(&mut *tx, p.id, next, code.as_deref(), now_ms()).await?;
    Ok(())
}

/// True when `p` is in `phase` and has made no choice there yet: where a move that leads to
/// `phase` has just brought them. That move sent again (a retry after an answer that was lost,
/// or refused with 503 once the move itself was stored) answers the state again rather than a
/// conflict.
async fn just_moved_to(
    flow: &Participation,
    p: &ParticipantRow,
    phase: Phase,
) -> Result<bool, FlowError> {
    if p.phase != phase {
        return Ok(false);
    }
    let Some(block) = phase.block() else {
        return Ok(true);
    };
    let (progress, _) =
        interaction::progress_and_plan(&flow.pool, p.id, block as i64, None).await?;
    Ok(progress.done == 0)
}

pub(super) async fn reload(
    flow: &Participation,
    p: &ParticipantRow,
) -> Result<ParticipantRow, FlowError> {
    Ok(flow
        .participants
        .get(&flow.pool, &p.code)
        .await?
        .expect("participants are never deleted"))
}

/// `consent`: agree leads to the instructions, declining ends the session with a code.
pub async fn consent(
    flow: &Participation,
    p: &ParticipantRow,
    agree: bool,
) -> Result<ParticipantRow, FlowError> {
    let phase = p.phase;
    let next = if agree {
        Phase::Instructions
    } else {
        Phase::Declined
    };
    if just_moved_to(flow, p, next).await? {
        return Ok(p.clone());
    }
    if phase != Phase::Consent {
        return Err(FlowError::OutOfTurn(format!(
            "consent was already given or declined (phase {phase})"
        )));
    }
    advance(flow, p, next).await?;
    reload(flow, p).await
}

/// `continue`: leaves the instructions or the break.
pub async fn proceed(
    flow: &Participation,
    p: &ParticipantRow,
) -> Result<ParticipantRow, FlowError> {
    let study = flow.study(p.study_id).await?;
    let practice = study.practice_interactions as u32;
    let phase = p.phase;
    let Some(next) = phase.after_continue(practice) else {
        for from in [Phase::Instructions, Phase::Break] {
            if let Some(to) = from.after_continue(practice)
                && just_moved_to(flow, p, to).await?
            {
                return Ok(p.clone());
            }
        }
        return Err(FlowError::OutOfTurn(format!(
            "there is nothing to continue from in phase {phase}"
        )));
    };
    advance(flow, p, next).await?;
    reload(flow, p).await
}

/// `practice/skip`: straight from the instructions or the practice to block 1.
pub async fn skip_practice(
    flow: &Participation,
    p: &ParticipantRow,
) -> Result<ParticipantRow, FlowError> {
    let phase = p.phase;
    if !matches!(phase, Phase::Instructions | Phase::Practice) {
        if just_moved_to(flow, p, Phase::Block1).await? {
            return Ok(p.clone());
        }
        return Err(FlowError::OutOfTurn(format!(
            "practice cannot be skipped in phase {phase}"
        )));
    }
    advance(flow, p, Phase::Block1).await?;
    reload(flow, p).await
}
