//! The participant flow over the database and the learners: what each API call does.

use std::f32::consts::FRAC_PI_2;

use crate::rng::SeededRng;
use axum::http::HeaderMap;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use super::AppState;
use super::error::ApiError;
use super::plays::{Play, RECENT};
use crate::agents::{Interaction, Mode, Plan};
use crate::db::interaction::{self, InteractionRow};
use crate::db::now_ms;
use crate::db::participant::{self, NewParticipant, ParticipantRow};
use crate::db::plan::{self, PlanRow};
use crate::db::study::{self, StudyRow};
use crate::envs::circle;
use crate::study::{Arm, Choice, ChoiceError, Game, Phase, RobotLabel, robot_label};

/// The default limit of a tag move: a quarter turn.
pub const DEFAULT_MAX_STEP: f32 = FRAC_PI_2;

/// What a participant's page needs to show where they are.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StateView {
    /// The participant's public code.
    pub participant: String,
    /// The study's slug.
    pub study: String,
    /// `tag` or `blocks`.
    pub game: Game,
    /// The phase.
    pub phase: Phase,
    /// The consent text.
    pub consent_text: String,
    /// The block being played (0 = practice).
    pub block: Option<u8>,
    /// The interaction to play now, 1-based.
    pub interaction: Option<i64>,
    /// Interactions in this block.
    pub of: Option<i64>,
    /// The robot's neutral name and colour.
    pub robot: Option<RobotLabel>,
    /// Tag: the last hiding place in this block.
    pub previous_theta: Option<f64>,
    /// Tag: the longest move allowed.
    pub max_step: f32,
    /// sha256 of the robot's stored plan for this interaction.
    pub plan_digest: Option<String>,
    /// Why the participant must wait, if they must.
    pub waiting: Option<Waiting>,
    /// The completion code, once finished or declined.
    pub completion_code: Option<String>,
    /// Where to go with it, once finished.
    pub completion_url: Option<String>,
}

/// Why a participant must wait.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Waiting {
    /// In words.
    pub reason: String,
    /// How far along, 0 to 1, if known.
    pub progress: Option<f64>,
}

/// The body of `POST /api/studies/{study}/participants`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntryRequest {
    /// Prolific's PROLIFIC_PID.
    pub prolific_pid: Option<String>,
    /// Prolific's STUDY_ID.
    pub study_id: Option<String>,
    /// Prolific's SESSION_ID.
    pub session_id: Option<String>,
    /// A label (brings the same participant back).
    pub label: Option<String>,
    /// A simulated participant.
    #[serde(default)]
    pub bot: bool,
}

/// The body of `POST /api/participants/{participant}/choices`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChoiceRequest {
    /// 0 (practice), 1 or 2.
    pub block: u8,
    /// 1-based interaction within the block.
    pub interaction: i64,
    /// Tag: where the participant hides, radians.
    pub theta: Option<f64>,
    /// Blocks: the block picked, 0–4.
    pub block_index: Option<i64>,
    /// Milliseconds from showing the interaction to the choice, as the browser measured.
    pub client_ms: Option<i64>,
}

/// What a choice got: the robot's path and the measures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResultView {
    /// The block.
    pub block: i64,
    /// The interaction.
    pub interaction: i64,
    /// The robot's 11 positions, home first.
    pub path: Vec<[f32; 2]>,
    /// Tag: the hiding place as stored.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta: Option<f64>,
    /// Tag: where that is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub person: Option<[f32; 2]>,
    /// Tag: final distance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
    /// Tag: caught.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub caught: Option<bool>,
    /// Tag: hid on the upper half.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper_half: Option<bool>,
    /// Blocks: the block picked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub block_index: Option<i64>,
    /// Blocks: the robot's block.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot_block: Option<i64>,
    /// Blocks: the participant's block.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub human_block: Option<i64>,
    /// Blocks: matched.
    #[serde(rename = "match", skip_serializing_if = "Option::is_none")]
    pub matched: Option<bool>,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// sha256 of `s`, hex.
pub fn sha256_hex(s: &str) -> String {
    hex(&Sha256::digest(s.as_bytes()))
}

fn random_string(n: usize, alphabet: &[u8]) -> String {
    let mut rng = rand::rng();
    (0..n)
        .map(|_| alphabet[rng.random_range(0..alphabet.len())] as char)
        .collect()
}

/// A random secret of `n` letters and digits.
pub fn new_secret(n: usize) -> String {
    random_string(
        n,
        b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789",
    )
}

fn new_token() -> String {
    new_secret(40)
}

fn new_code() -> String {
    format!(
        "p{}",
        random_string(12, b"abcdefghijkmnpqrstuvwxyz23456789")
    )
}

fn completion_code() -> String {
    random_string(8, b"ABCDEFGHJKLMNPQRSTUVWXYZ23456789")
}

fn study_not_found(slug: &str) -> ApiError {
    ApiError::NotFound(format!("no study named {slug:?}"))
}

fn check_field(name: &str, v: &Option<String>) -> Result<(), ApiError> {
    match v {
        Some(s) if s.is_empty() || s.len() > 200 => Err(ApiError::Unprocessable(format!(
            "{name} must be 1 to 200 characters"
        ))),
        _ => Ok(()),
    }
}

/// Enters a study: a new participant, or the same one again for the same external id.
pub async fn enter(
    state: &AppState,
    slug: &str,
    req: EntryRequest,
) -> Result<(ParticipantRow, String), ApiError> {
    for (name, v) in [
        ("prolific_pid", &req.prolific_pid),
        ("study_id", &req.study_id),
        ("session_id", &req.session_id),
        ("label", &req.label),
    ] {
        check_field(name, v)?;
    }
    let study = study::by_slug(&state.pool, slug)
        .await?
        .ok_or_else(|| study_not_found(slug))?;
    let key = match (&req.prolific_pid, &req.label) {
        (Some(pid), _) => Some(format!("prolific:{pid}")),
        (None, Some(label)) => Some(format!("label:{label}")),
        (None, None) => None,
    };
    let token = new_token();
    let hash = sha256_hex(&token);
    if let Some(key) = &key
        && let Some(p) = participant::by_external_key(&state.pool, study.id, key).await?
    {
        set_token(state, &p, &hash).await?;
        return Ok((p, token));
    }
    if !study.open {
        return Err(ApiError::Forbidden(format!("the study {slug:?} is closed")));
    }
    let new = NewParticipant {
        study_id: study.id,
        code: new_code(),
        token_hash: hash.clone(),
        external_key: key.clone(),
        prolific_pid: req.prolific_pid,
        prolific_study_id: req.study_id,
        prolific_session_id: req.session_id,
        label: req.label,
        is_bot: req.bot,
    };
    let to_insert = new.clone();
    let inserted = state
        .writer
        .run(move |c| Box::pin(async move { participant::insert(c, &to_insert, now_ms()).await }))
        .await;
    match inserted {
        Ok(_) => {}
        // Two first visits with the same id at once: the other one won; join it.
        Err(sqlx::Error::Database(e)) if e.is_unique_violation() && key.is_some() => {
            let p = participant::by_external_key(
                &state.pool,
                study.id,
                key.as_deref().unwrap_or_default(),
            )
            .await?
            .ok_or_else(|| ApiError::Internal(anyhow::anyhow!("participant vanished")))?;
            set_token(state, &p, &hash).await?;
            return Ok((p, token));
        }
        Err(e) => return Err(e.into()),
    }
    let p = participant::by_code(&state.pool, &new.code)
        .await?
        .expect("just inserted");
    Ok((p, token))
}

async fn set_token(state: &AppState, p: &ParticipantRow, hash: &str) -> sqlx::Result<()> {
    let (id, hash) = (p.id, hash.to_string());
    state
        .writer
        .run(move |c| Box::pin(async move { participant::set_token(c, id, &hash).await }))
        .await?;
    state.participants.forget(&p.code);
    Ok(())
}

/// The participant with this code, if the request carries their token.
pub async fn authorize(
    state: &AppState,
    code: &str,
    headers: &HeaderMap,
) -> Result<ParticipantRow, ApiError> {
    let p = state
        .participants
        .get(&state.pool, code)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no participant {code:?}")))?;
    match bearer(headers) {
        Some(token) if token_matches(token, &p.token_hash) => Ok(p),
        _ => Err(ApiError::Unauthorized),
    }
}

/// The token of an `Authorization: Bearer` header, if the request has one.
pub fn bearer(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim)
}

/// True when `token` hashes to `hash` (sha256, hex), compared in constant time.
pub fn token_matches(token: &str, hash: &str) -> bool {
    bool::from(sha256_hex(token.trim()).as_bytes().ct_eq(hash.as_bytes()))
}

fn phase_of(p: &ParticipantRow) -> Result<Phase, ApiError> {
    p.phase
        .parse()
        .map_err(|e: String| ApiError::Internal(anyhow::anyhow!(e)))
}

fn game_of(s: &StudyRow) -> Result<Game, ApiError> {
    s.game
        .parse()
        .map_err(|e: String| ApiError::Internal(anyhow::anyhow!(e)))
}

fn block_size(s: &StudyRow, block: u8) -> i64 {
    if block == 0 {
        s.practice_interactions
    } else {
        s.interactions_per_method
    }
}

/// The participant's state, making (and storing) the robot's plan of the current interaction.
pub async fn view(state: &AppState, p: &ParticipantRow) -> Result<StateView, ApiError> {
    if phase_of(p)?.block().is_none() {
        return view_at(state, p, &mut None).await;
    }
    let mut slot = state.plays.lock(p.id).await;
    let view = view_at(state, p, &mut slot).await;
    if matches!(view, Err(ApiError::Internal(_) | ApiError::Busy)) {
        *slot = None;
    }
    view
}

/// The participant's play of `block`: the one held, or read from the database.
async fn current_play<'a>(
    state: &AppState,
    slot: &'a mut Option<Play>,
    participant_id: i64,
    block: i64,
) -> Result<&'a mut Play, ApiError> {
    if slot.as_ref().is_none_or(|play| play.block != block) {
        let (progress, plan) =
            interaction::progress_and_plan(&state.pool, participant_id, block, None).await?;
        *slot = Some(Play::read(block, progress, plan));
    }
    Ok(slot.as_mut().expect("just read"))
}

/// [`view`] with the participant's play locked by the caller.
async fn view_at(
    state: &AppState,
    p: &ParticipantRow,
    slot: &mut Option<Play>,
) -> Result<StateView, ApiError> {
    let study = state.study(p.study_id).await?;
    let game = game_of(&study)?;
    let phase = phase_of(p)?;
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
        max_step: state.config.max_step,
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
    let play = current_play(state, slot, p.id, block as i64).await?;
    let progress = play.progress;
    v.block = Some(block);
    v.interaction = Some(progress.done + 1);
    v.of = Some(block_size(&study, block));
    v.robot = Some(robot_label(block));
    if game == Game::Tag {
        v.previous_theta = progress.last_choice;
    }
    match ensure_plan(state, &study, p, block, play).await? {
        Ok(plan) => v.plan_digest = Some(plan.digest),
        Err(waiting) => v.waiting = Some(waiting),
    }
    Ok(v)
}

/// The stored plan of the play's next interaction, made now if there is none;
/// `Err(Waiting)` while the robot cannot plan yet.
async fn ensure_plan(
    state: &AppState,
    study: &StudyRow,
    p: &ParticipantRow,
    block: u8,
    play: &mut Play,
) -> Result<Result<PlanRow, Waiting>, ApiError> {
    if let Some(plan) = &play.next_plan {
        return Ok(Ok(plan.clone()));
    }
    let row = match make_plan(state, study, p, block, play).await? {
        Ok(row) => row,
        Err(waiting) => return Ok(Err(waiting)),
    };
    let stored = state.writer.insert_plan(row).await?;
    play.next_plan = Some(stored.clone());
    Ok(Ok(stored))
}

/// The robot's plan of the play's next interaction, not stored yet; `Err(Waiting)` while the
/// robot cannot plan.
async fn make_plan(
    state: &AppState,
    study: &StudyRow,
    p: &ParticipantRow,
    block: u8,
    play: &mut Play,
) -> Result<Result<PlanRow, Waiting>, ApiError> {
    let idx = play.progress.done + 1;
    let game = game_of(study)?;
    let (method, made, updates) = if block == 0 {
        ("scripted".to_string(), game.scripted_plan(), 0)
    } else {
        let arm = p.arm.as_deref().and_then(Arm::parse).ok_or_else(|| {
            ApiError::Internal(anyhow::anyhow!("a participant in a block without an order"))
        })?;
        let method = arm.method(block);
        let learner = state.learner(study.id, method).ok_or_else(|| {
            ApiError::Internal(anyhow::anyhow!("no learner for study {}", study.slug))
        })?;
        if state.config.lockstep && learner.planner().is_some() {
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
                    let recent = stored_recent(state, p.id, block as i64, keep).await?;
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
        let seed = state.config.seed ^ ((p.id as u64) << 20) ^ ((block as u64) << 16) ^ idx as u64;
        let updates = planner.updates();
        // About 0.1 ms, yet off the async workers: inline measured slower under load (README).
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
        .map_err(|e| ApiError::Internal(e.into()))?;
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
async fn stored_recent(
    state: &AppState,
    participant_id: i64,
    block: i64,
    n: usize,
) -> Result<Vec<Interaction>, ApiError> {
    let rows = interaction::recent_with_plans(&state.pool, participant_id, block, n as i64).await?;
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

/// Moves a participant to `next`, assigning the order of the robots on entering block 1 and a
/// completion code on finishing, in one transaction.
async fn advance(state: &AppState, p: &ParticipantRow, next: Phase) -> Result<(), ApiError> {
    let code = p.code.clone();
    let p = p.clone();
    state
        .writer
        .run(move |c| {
            Box::pin(async move {
                let mut tx = crate::db::begin_write(c).await?;
                advance_in(&mut tx, &p, next).await?;
                tx.commit().await
            })
        })
        .await?;
    state.participants.forget(&code);
    Ok(())
}

/// [`advance`] inside a transaction the caller commits.
async fn advance_in(
    tx: &mut sqlx::SqliteConnection,
    p: &ParticipantRow,
    next: Phase,
) -> sqlx::Result<()> {
    if next == Phase::Block1 && p.arm.is_none() {
        let (finished, unfinished) = participant::arm_counts(&mut *tx, p.study_id).await?;
        participant::set_arm(&mut *tx, p.id, Arm::next(finished, unfinished).name()).await?;
    }
    let code = next.is_final().then(completion_code);
    participant::set_phase(&mut *tx, p.id, next.name(), code.as_deref(), now_ms()).await?;
    Ok(())
}

async fn reload(state: &AppState, p: &ParticipantRow) -> Result<ParticipantRow, ApiError> {
    Ok(state
        .participants
        .get(&state.pool, &p.code)
        .await?
        .expect("participants are never deleted"))
}

/// `consent`: agree leads to the instructions, declining ends the session with a code.
pub async fn consent(
    state: &AppState,
    p: &ParticipantRow,
    agree: bool,
) -> Result<ParticipantRow, ApiError> {
    let phase = phase_of(p)?;
    if phase != Phase::Consent {
        return Err(ApiError::Conflict(format!(
            "consent was already given or declined (phase {phase})"
        )));
    }
    advance(
        state,
        p,
        if agree {
            Phase::Instructions
        } else {
            Phase::Declined
        },
    )
    .await?;
    reload(state, p).await
}

/// `continue`: leaves the instructions or the break.
pub async fn proceed(state: &AppState, p: &ParticipantRow) -> Result<ParticipantRow, ApiError> {
    let study = state.study(p.study_id).await?;
    let phase = phase_of(p)?;
    let next = phase
        .after_continue(study.practice_interactions as u32)
        .ok_or_else(|| {
            ApiError::Conflict(format!(
                "there is nothing to continue from in phase {phase}"
            ))
        })?;
    advance(state, p, next).await?;
    reload(state, p).await
}

/// `practice/skip`: straight from the instructions or the practice to block 1.
pub async fn skip_practice(
    state: &AppState,
    p: &ParticipantRow,
) -> Result<ParticipantRow, ApiError> {
    let phase = phase_of(p)?;
    if !matches!(phase, Phase::Instructions | Phase::Practice) {
        return Err(ApiError::Conflict(format!(
            "practice cannot be skipped in phase {phase}"
        )));
    }
    advance(state, p, Phase::Block1).await?;
    reload(state, p).await
}

fn parse_choice(game: Game, req: &ChoiceRequest) -> Result<Choice, ApiError> {
    let bad = |e: ChoiceError| ApiError::Unprocessable(e.to_string());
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

/// The result of a stored interaction, as the page shows it.
pub fn result_view(game: Game, row: &InteractionRow, plan: &PlanRow) -> ResultView {
    let path = plan
        .states()
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let tag = game == Game::Tag;
    ResultView {
        block: row.block,
        interaction: row.idx,
        path,
        theta: tag.then_some(row.choice),
        person: tag.then(|| circle::point(row.choice as f32)),
        distance: row.distance,
        caught: row.caught,
        upper_half: row.upper_half,
        block_index: (!tag).then_some(row.choice as i64),
        robot_block: row.robot_block,
        human_block: row.human_block,
        matched: row.matched,
    }
}

/// `choices`: checks the choice, scores the stored plan, stores the interaction once, moves
/// the participant on, and hands the interaction to the robot's learner. Answers the result
/// and the participant's state afterwards.
pub async fn submit_choice(
    state: &AppState,
    p: &ParticipantRow,
    req: ChoiceRequest,
) -> Result<(ResultView, StateView), ApiError> {
    let mut slot = state.plays.lock(p.id).await;
    let answer = async {
        let (result, p) = choose(state, p, req, &mut slot).await?;
        Ok((result, view_at(state, &p, &mut slot).await?))
    }
    .await;
    // A read or write that failed may have left the play ahead of the database: read the
    // block again next time (also after a write refused by a full queue). Other refusals (4xx,
    // 503 while training) are decided before anything changes.
    if matches!(answer, Err(ApiError::Internal(_) | ApiError::Busy)) {
        *slot = None;
    }
    answer
}

/// [`submit_choice`] up to the stored result, with the participant's play locked; answers the
/// participant as they are afterwards.
async fn choose(
    state: &AppState,
    p: &ParticipantRow,
    req: ChoiceRequest,
    slot: &mut Option<Play>,
) -> Result<(ResultView, ParticipantRow), ApiError> {
    let study = state.study(p.study_id).await?;
    let game = game_of(&study)?;
    let choice = parse_choice(game, &req)?;
    if let Choice::Theta(t) = choice
        && !t.is_finite()
    {
        return Err(ApiError::Unprocessable(ChoiceError::NotFinite.to_string()));
    }
    let block = req.block as i64;
    let play = current_play(state, slot, p.id, block).await?;
    // Interactions are stored in order, so `done` says whether this one is stored already.
    let progress = play.progress;
    // A resubmission: the same choice gets the same answer, another one a conflict.
    if (1..=progress.done).contains(&req.interaction)
        && let Some(row) = interaction::get(&state.pool, p.id, block, req.interaction).await?
    {
        let result = resubmitted(state, game, &row, choice).await?;
        return Ok((result, p.clone()));
    }
    let phase = phase_of(p)?;
    let current = phase.block();
    if current != Some(req.block) || req.interaction != progress.done + 1 {
        let now = match current {
            Some(b) if b == req.block => format!("interaction {} of block {b}", progress.done + 1),
            Some(b) => {
                let (now, _) =
                    interaction::progress_and_plan(&state.pool, p.id, b as i64, None).await?;
                format!("interaction {} of block {b}", now.done + 1)
            }
            None => format!("no interaction (phase {phase})"),
        };
        return Err(ApiError::Conflict(format!(
            "it is {now} now, not interaction {} of block {}",
            req.interaction, req.block
        )));
    }
    let plan = match ensure_plan(state, &study, p, req.block, play).await? {
        Ok(plan) => plan,
        Err(w) => {
            return Err(ApiError::Unavailable(format!(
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
        .validate(choice, previous, state.config.max_step)
        .map_err(|e| ApiError::Unprocessable(e.to_string()))?;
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
            let arm = p.arm.as_deref().and_then(Arm::parse).ok_or_else(|| {
                ApiError::Internal(anyhow::anyhow!("a participant in a block without an order"))
            })?;
            state.learner(study.id, arm.method(req.block))
        }
    };
    // The next interaction's plan is made before the choice is stored and queued with it, so
    // that both are written in one turn of the writer (interactions before plans).
    if play.recent.is_none() && block > 0 {
        // Read now, while the database holds what the play does.
        play.recent = Some(stored_recent(state, p.id, block, RECENT).await?.into());
    }
    play.stored(row.choice, learned.clone());
    // Lockstep: the next plan waits for the robot to learn from this interaction, so it is
    // made after the interaction is stored and handed over (below), not queued with it.
    let plan_after = state.config.lockstep && learner.is_some();
    let (stored, planned) = match next {
        Some(next) => (finish_block(state, &row, p, next).await, None),
        None if plan_after => (state.writer.insert_interaction(row.clone()).await, None),
        None => match make_plan(state, &study, p, req.block, play).await? {
            Ok(next_plan) => {
                let (stored, planned) = tokio::join!(
                    state.writer.insert_interaction(row.clone()),
                    state.writer.insert_plan(next_plan)
                );
                (stored, Some(planned))
            }
            Err(_) => (state.writer.insert_interaction(row.clone()).await, None),
        },
    };
    if !stored? {
        // Stored meanwhile by someone not holding the lock: answer as for a resubmission,
        // and read the block again next time.
        *slot = None;
        let stored = interaction::get(&state.pool, p.id, block, req.interaction)
            .await?
            .expect("the conflicting row exists");
        let result = resubmitted(state, game, &stored, choice).await?;
        return Ok((result, reload(state, p).await?));
    }
    // Told before the plan's outcome: a failed plan write must not lose the interaction.
    if let Some(learner) = &learner {
        learner.observe(p.id as u64, learned);
    }
    play.next_plan = planned.transpose()?;
    if plan_after && next.is_none() {
        // A plan that cannot be made or stored now is made by the next read of the state.
        if let Ok(next_plan) = make_plan(state, &study, p, req.block, play).await? {
            play.next_plan = Some(state.writer.insert_plan(next_plan).await?);
        }
    }
    let p = match next {
        Some(_) => reload(state, p).await?,
        None => p.clone(),
    };
    Ok((result_view(game, &row, &plan), p))
}

/// Stores the last interaction of a block and moves the participant on, in one transaction;
/// false when the interaction was stored already.
async fn finish_block(
    state: &AppState,
    row: &InteractionRow,
    p: &ParticipantRow,
    next: Phase,
) -> sqlx::Result<bool> {
    let (row, who) = (row.clone(), p.clone());
    let stored = state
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
    state.participants.forget(&p.code);
    stored
}

async fn resubmitted(
    state: &AppState,
    game: Game,
    row: &InteractionRow,
    choice: Choice,
) -> Result<ResultView, ApiError> {
    if !same_choice(row.choice, choice) {
        return Err(ApiError::Conflict(format!(
            "interaction {} of block {} is already stored with another choice",
            row.idx, row.block
        )));
    }
    let plan = plan::get(&state.pool, row.participant_id, row.block, row.idx)
        .await?
        .ok_or_else(|| ApiError::Internal(anyhow::anyhow!("an interaction without its plan")))?;
    Ok(result_view(game, row, &plan))
}
