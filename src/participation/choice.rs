//! A participant's choice: checked, scored against the stored plan, stored once, learned from.

use super::phase::{advance_in, reload};
use super::plan::{current_play, ensure_plan, make_plan, stored_recent, view_at};
use super::plays::{Play, RECENT};
use super::view::{ChoiceRequest, ResultView, StateView, result_view};
use super::{FlowError, Participation, block_size};
use crate::db::interaction::{self, InteractionRow};
use crate::db::now_ms;
use crate::db::participant::ParticipantRow;
use crate::db::plan;
use crate::envs::circle;
use crate::study::{Choice, ChoiceError, Game, Phase};

fn parse_choice(game: Game, req: &ChoiceRequest) -> Result<Choice, FlowError> {
    let bad = |e: ChoiceError| FlowError::Invalid(e.to_string());
    match (game, req.theta, req.block_index) {
        (Game::Tag, Some(t), None) => Ok(Choice::Theta(t as f32)),
        (Game::Blocks, None, Some(b)) => {
            if (0..5).contains(&b) {
                Ok(Choice::Block(b as usize))
            } else {
                Err(bad(ChoiceError::NoSuchBlock(b)))
            }
        }
        (Game::Tag, _, _) => Err(bad(ChoiceError::WrongGame(
            game,
            "theta (and no block_index)",
        ))),
        (Game::Blocks, _, _) => Err(bad(ChoiceError::WrongGame(
            game,
            "block_index (and no theta)",
        ))),
    }
}

fn same_choice(stored: f64, new: Choice) -> bool {
    match new {
        Choice::Theta(t) => (circle::wrap(t) as f64 - stored).abs() < 1e-5,
        Choice::Block(b) => stored == b as f64,
    }
}

/// `choices`: checks the choice, scores the stored plan, stores the interaction once, moves
/// the participant on, and hands the interaction to the robot's learner. Answers the result
/// and the participant's state afterwards.
pub async fn submit_choice(
    flow: &Participation,
    p: &ParticipantRow,
    req: ChoiceRequest,
) -> Result<(ResultView, StateView), FlowError> {
    let mut slot = flow.plays.lock(p.id).await;
    let answer = async {
        let (result, p) = choose(flow, p, req, &mut slot).await?;
        Ok((result, view_at(flow, &p, &mut slot).await?))
    }
    .await;
    // A read or write that failed may have left the play ahead of the database: read the
    // block again next time (also after a write refused by a full queue). Other refusals (4xx,
    // 503 while training) are decided before anything changes.
    if matches!(answer, Err(FlowError::Internal(_) | FlowError::Busy)) {
        *slot = None;
    }
    answer
}

/// [`submit_choice`] up to the stored result, with the participant's play locked; answers the
/// participant as they are afterwards.
async fn choose(
    flow: &Participation,
    p: &ParticipantRow,
    req: ChoiceRequest,
    slot: &mut Option<Play>,
) -> Result<(ResultView, ParticipantRow), FlowError> {
    let study = flow.study(p.study_id).await?;
    let game = study.game;
    let choice = parse_choice(game, &req)?;
    if let Choice::Theta(t) = choice
        && !t.is_finite()
    {
        return Err(FlowError::Invalid(ChoiceError::NotFinite.to_string()));
    }
    let block = req.block as i64;
    let play = current_play(flow, slot, p.id, block).await?;
    // Interactions are stored in order, so `done` says whether this one is stored already.
    let progress = play.progress;
    // A resubmission: the same choice gets the same answer, another one a conflict.
    if (1..=progress.done).contains(&req.interaction)
        && let Some(row) = interaction::get(&flow.pool, p.id, block, req.interaction).await?
    {
        let result = resubmitted(flow, game, &row, choice).await?;
        return Ok((result, p.clone()));
    }
    let phase = p.phase;
    let current = phase.block();
    if current != Some(req.block) || req.interaction != progress.done + 1 {
        let now = match current {
            Some(b) if b == req.block => format!("interaction {} of block {b}", progress.done + 1),
            Some(b) => {
                let (now, _) =
                    interaction::progress_and_plan(&flow.pool, p.id, b as i64, None).await?;
                format!("interaction {} of block {b}", now.done + 1)
            }
            None => format!("no interaction (phase {phase})"),
        };
        return Err(FlowError::OutOfTurn(format!(
            "it is {now} now, not interaction {} of block {}",
            req.interaction, req.block
        )));
    }
    let plan = match ensure_plan(flow, &study, p, req.block, play).await? {
        Ok(plan) => plan,
        Err(w) => {
            return Err(FlowError::NotReady(format!(
                "{}; try again shortly",
                w.reason
            )));
        }
    };
    let previous = match game {
        Game::Tag => progress.last_choice.map(|t| t as f32),
        Game::Blocks => None,
    };
    let choice = game
        .validate(choice, previous, flow.config.max_step)
        .map_err(|e| FlowError::Invalid(e.to_string()))?;
    let states = plan.states();
    let scored = game.score(&states, choice);
    let row = InteractionRow {
        id: 0,
        participant_id: p.id,
        study_id: study.id,
        block,
        idx: req.interaction,
        method: plan.method.clone(),
        practice: block == 0,
        is_bot: p.is_bot,
        choice: choice.value(),
        rewards: serde_json::to_string(&scored.rewards).map_err(anyhow::Error::from)?,
        reward: scored.reward as f64,
        distance: scored.distance.map(f64::from),
        caught: scored.caught,
        upper_half: scored.upper_half,
        robot_block: scored.robot_block.map(|b| b as i64),
        human_block: scored.human_block.map(|b| b as i64),
        matched: scored.matched,
        updates_at_plan: plan.updates,
        received_ms: now_ms(),
        client_ms: req.client_ms,
    };
    let next = (req.interaction >= block_size(&study, req.block))
        .then(|| phase.after_block())
        .flatten();
    let learned = Game::interaction(&states, &plan.actions(), &scored.rewards);
    let learner = match block {
        0 => None,
        _ => {
            let arm = p.arm.ok_or_else(|| {
                FlowError::Internal(anyhow::anyhow!("a participant in a block without an order"))
            })?;
            flow.learner(study.id, arm.method(req.block))
        }
    };
    // The next interaction's plan is made before the choice is stored and queued with it, so
    // that both are written in one turn of the writer (interactions before plans).
    if play.recent.is_none() && block > 0 {
        // Read now, while the database holds what the play does.
        play.recent = Some(stored_recent(flow, p.id, block, RECENT).await?.into());
    }
    play.stored(row.choice, learned.clone());
    // Lockstep: the next plan waits for the robot to learn from this interaction, so it is
    // made after the interaction is stored and handed over (below), not queued with it.
    let plan_after = flow.config.lockstep && learner.is_some();
    let (stored, planned) = match next {
        Some(next) => (finish_block(flow, &row, p, next).await, None),
        None if plan_after => (flow.writer.insert_interaction(row.clone()).await, None),
        None => match make_plan(flow, &study, p, req.block, play).await? {
            Ok(next_plan) => {
                let (stored, planned) = tokio::join!(
                    flow.writer.insert_interaction(row.clone()),
                    flow.writer.insert_plan(next_plan)
                );
                (stored, Some(planned))
            }
            Err(_) => (flow.writer.insert_interaction(row.clone()).await, None),
        },
    };
    if !stored? {
        // Stored meanwhile by someone not holding the lock: answer as for a resubmission,
        // and read the block again next time.
        *slot = None;
        let stored = interaction::get(&flow.pool, p.id, block, req.interaction)
            .await?
            .expect("the conflicting row exists");
        let result = resubmitted(flow, game, &stored, choice).await?;
        return Ok((result, reload(flow, p).await?));
    }
    // Told before the plan's outcome: a failed plan write must not lose the interaction.
    if let Some(learner) = &learner {
        learner.observe(p.id as u64, learned);
    }
    play.next_plan = planned.transpose()?;
    if plan_after && next.is_none() {
        // A plan that cannot be made or stored now is made by the next read of the flow.
        if let Ok(next_plan) = make_plan(flow, &study, p, req.block, play).await? {
            play.next_plan = Some(flow.writer.insert_plan(next_plan).await?);
        }
    }
    let p = match next {
        Some(_) => reload(flow, p).await?,
        None => p.clone(),
    };
    Ok((result_view(game, &row, &plan), p))
}

/// Stores the last interaction of a block and moves the participant on, in one transaction;
/// false when the interaction was stored already.
async fn finish_block(
    flow: &Participation,
    row: &InteractionRow,
    p: &ParticipantRow,
    next: Phase,
) -> sqlx::Result<bool> {
    let (row, who) = (row.clone(), p.clone());
    let stored = flow
        .writer
        .run(move |c| {
            Box::pin(async move {
                let mut tx = crate::db::begin_write(c).await?;
                let stored = interaction::insert(&mut *tx, &row).await?;
                if stored {
                    advance_in(&mut tx, &who, next).await?;
                    tx.commit().await?;
                }
                Ok(stored)
            })
        })
        .await;
    flow.participants.forget(&p.code);
    stored
}

async fn resubmitted(
    flow: &Participation,
    game: Game,
    row: &InteractionRow,
    choice: Choice,
) -> Result<ResultView, FlowError> {
    if !same_choice(row.choice, choice) {
        return Err(FlowError::OutOfTurn(format!(
            "interaction {} of block {} is already stored with another choice",
            row.idx, row.block
        )));
    }
    let plan = plan::get(&flow.pool, row.participant_id, row.block, row.idx)
        .await?
        .ok_or_else(|| FlowError::Internal(anyhow::anyhow!("an interaction without its plan")))?;
    Ok(result_view(game, row, &plan))
}
