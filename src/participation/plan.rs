//! The robot's plan of a participant's next interaction: read, or made and stored.

use rand::SeedableRng;

use super::plays::{Play, RECENT};
use super::secret::sha256_hex;
use super::view::{StateView, Waiting};
use super::{FlowError, Participation, block_size};
use crate::agents::{Interaction, Mode, Plan};
use crate::db::interaction;
use crate::db::now_ms;
use crate::db::participant::ParticipantRow;
use crate::db::plan::PlanRow;
use crate::db::study::StudyRow;
use crate::rng::SeededRng;
use crate::study::{Game, Phase, robot_label};

/// The participant's state, making (and storing) the robot's plan of the current interaction.
pub async fn view(flow: &Participation, p: &ParticipantRow) -> Result<StateView, FlowError> {
    if p.phase.block().is_none() {
        return view_at(flow, p, &mut None).await;
    }
    let mut slot = flow.plays.lock(p.id).await;
    let view = view_at(flow, p, &mut slot).await;
    if matches!(view, Err(FlowError::Internal(_) | FlowError::Busy)) {
        *slot = None;
    }
    view
}

/// The participant's play of `block`: the one held, or read from the database.
pub(super) async fn current_play<'a>(
    flow: &Participation,
    slot: &'a mut Option<Play>,
    participant_id: i64,
    block: i64,
) -> Result<&'a mut Play, FlowError> {
    if slot.as_ref().is_none_or(|play| play.block != block) {
        let (progress, plan) =
            interaction::progress_and_plan(&flow.pool, participant_id, block, None).await?;
        *slot = Some(Play::read(block, progress, plan));
    }
    Ok(slot.as_mut().expect("just read"))
}

/// [`view`] with the participant's play locked by the caller.
pub(super) async fn view_at(
    flow: &Participation,
    p: &ParticipantRow,
    slot: &mut Option<Play>,
) -> Result<StateView, FlowError> {
    let study = flow.study(p.study_id).await?;
    let game = study.game;
    let phase = p.phase;
    let mut v = StateView {
        participant: p.code.clone(),
        study: study.slug.clone(),
        game,
        phase,
        consent_text: study.consent_text.clone(),
        block: None,
        interaction: None,
        of: None,
        robot: None,
        previous_theta: None,
        max_step: flow.config.max_step,
        plan_digest: None,
        waiting: None,
        completion_code: p.completion_code.clone(),
        completion_url: None,
    };
    if phase == Phase::Done
        && let (Some(url), Some(code)) = (&study.completion_url, &p.completion_code)
    {
        v.completion_url = Some(format!("{url}{code}"));
    }
    let Some(block) = phase.block() else {
        *slot = None;
        return Ok(v);
    };
    let play = current_play(flow, slot, p.id, block as i64).await?;
    let progress = play.progress;
    v.block = Some(block);
    v.interaction = Some(progress.done + 1);
    v.of = Some(block_size(&study, block));
    v.robot = Some(robot_label(block));
    if game == Game::Tag {
        v.previous_theta = progress.last_choice;
    }
    match ensure_plan(flow, &study, p, block, play).await? {
        Ok(plan) => v.plan_digest = Some(plan.digest),
        Err(waiting) => v.waiting = Some(waiting),
    }
    Ok(v)
}

/// The stored plan of the play's next interaction, made now if there is none;
/// `Err(Waiting)` while the robot cannot plan yet.
pub(super) async fn ensure_plan(
    flow: &Participation,
    study: &StudyRow,
    p: &ParticipantRow,
    block: u8,
    play: &mut Play,
) -> Result<Result<PlanRow, Waiting>, FlowError> {
    if let Some(plan) = &play.next_plan {
        return Ok(Ok(plan.clone()));
    }
    let row = match make_plan(flow, study, p, block, play).await? {
        Ok(row) => row,
        Err(waiting) => return Ok(Err(waiting)),
    };
    let stored = flow.writer.insert_plan(row).await?;
    play.next_plan = Some(stored.clone());
    Ok(Ok(stored))
}

/// The robot's plan of the play's next interaction, not stored yet; `Err(Waiting)` while the
/// robot cannot plan.
pub(super) async fn make_plan(
    flow: &Participation,
    study: &StudyRow,
    p: &ParticipantRow,
    block: u8,
    play: &mut Play,
) -> Result<Result<PlanRow, Waiting>, FlowError> {
    let idx = play.progress.done + 1;
    let game = study.game;
    let (method, made, updates) = if block == 0 {
        ("scripted".to_string(), game.scripted_plan(), 0)
    } else {
        let arm = p.arm.ok_or_else(|| {
            FlowError::Internal(anyhow::anyhow!("a participant in a block without an order"))
        })?;
        let method = arm.method(block);
        let learner = flow.learner(study.id, method).ok_or_else(|| {
            FlowError::Internal(anyhow::anyhow!("no learner for study {}", study.slug))
        })?;
        if flow.config.lockstep && learner.planner().is_some() {
            // The robot plans only once it has done every update its schedule asks for (a
            // robot still pretraining answers at once that it is not ready).
            learner.caught_up().await;
        }
        let Some(planner) = learner.planner() else {
            let status = learner.status();
            let progress = status
                .pretraining
                .map(|(done, total)| done as f64 / total.max(1) as f64);
            return Ok(Err(Waiting {
                reason: "the robots are still training".to_string(),
                progress,
            }));
        };
        // The latent needs a full history; before there is one it is zeros.
        let k = planner.history_len();
        let history = if k > 0 && idx > k as i64 {
            match play.last(k) {
                Some(history) => history,
                None => {
                    let keep = RECENT.max(k);
                    let recent = stored_recent(flow, p.id, block as i64, keep).await?;
                    let history = recent[recent.len().saturating_sub(k)..].to_vec();
                    if keep == RECENT {
                        play.recent = Some(recent.into());
                    }
                    history
                }
            }
        } else {
            Vec::new()
        };
        let seed = flow.config.seed ^ ((p.id as u64) << 20) ^ ((block as u64) << 16) ^ idx as u64;
        let updates = planner.updates();
        // About 0.1 ms, yet off the async workers: inline measured slower under load (docs/design.md).
        let plan: Plan = tokio::task::spawn_blocking(move || {
            let mut rng = SeededRng::seed_from_u64(seed);
            planner.plan(
                &history,
                |s, a| game.transition(s, a),
                Mode::Explore,
                &mut rng,
            )
        })
        .await
        .map_err(|e| FlowError::Internal(e.into()))?;
        (method.name().to_string(), plan, updates)
    };
    let states = serde_json::to_string(&made.states).map_err(anyhow::Error::from)?;
    let row = PlanRow {
        participant_id: p.id,
        block: block as i64,
        idx,
        method,
        digest: sha256_hex(&states),
        states,
        actions: serde_json::to_string(&made.actions).map_err(anyhow::Error::from)?,
        latent: serde_json::to_string(&made.latent).map_err(anyhow::Error::from)?,
        updates: updates as i64,
        created_ms: now_ms(),
    };
    Ok(Ok(row))
}

/// The last `n` interactions of a block as stored, oldest first, as the agent sees them.
pub(super) async fn stored_recent(
    flow: &Participation,
    participant_id: i64,
    block: i64,
    n: usize,
) -> Result<Vec<Interaction>, FlowError> {
    let rows = interaction::recent_with_plans(&flow.pool, participant_id, block, n as i64).await?;
    let parse = |s: &str| serde_json::from_str::<Vec<f32>>(s).map_err(anyhow::Error::from);
    Ok(rows
        .iter()
        .map(|(states, actions, rewards)| {
            Ok(Game::interaction(
                &parse(states)?,
                &parse(actions)?,
                &parse(rewards)?,
            ))
        })
        .collect::<anyhow::Result<_>>()?)
}
