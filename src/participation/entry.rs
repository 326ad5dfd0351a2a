//! Entering a study, and knowing a participant again by their token.

use super::secret::{new_code, new_token, sha256_hex, token_matches};
use super::view::EntryRequest;
use super::{FlowError, Participation};
use crate::db::now_ms;
use crate::db::participant::{self, NewParticipant, ParticipantRow};
use crate::db::study;

fn study_not_found(slug: &str) -> FlowError {
    FlowError::NotFound(format!("no study named {slug:?}"))
}

fn check_field(name: &str, v: &Option<String>) -> Result<(), FlowError> {
    match v {
        Some(s) if s.is_empty() || s.len() > 200 => Err(FlowError::Invalid(format!(
            "{name} must be 1 to 200 characters"
        ))),
        _ => Ok(()),
    }
}

/// Enters a study: a new participant, or the same one again for the same external id.
pub async fn enter(
    flow: &Participation,
    slug: &str,
    req: EntryRequest,
) -> Result<(ParticipantRow, String), FlowError> {
    for (name, v) in [
        ("prolific_pid", &req.prolific_pid),
        ("study_id", &req.study_id),
        ("session_id", &req.session_id),
        ("label", &req.label),
    ] {
        check_field(name, v)?;
    }
    let study = study::by_slug(&flow.pool, slug)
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
        && let Some(p) = participant::by_external_key(&flow.pool, study.id, key).await?
    {
        set_token(flow, &p, &hash).await?;
        return Ok((p, token));
    }
    if !study.open {
        return Err(FlowError::Closed(format!("the study {slug:?} is closed")));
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
    let inserted = flow
        .writer
        .run(move |c| Box::pin(async move { participant::insert(c, &to_insert, now_ms()).await }))
        .await;
    match inserted {
        Ok(_) => {}
        // Two first visits with the same id at once: the other one won; join it.
        Err(sqlx::Error::Database(e)) if e.is_unique_violation() && key.is_some() => {
            let p = participant::by_external_key(
                &flow.pool,
                study.id,
                key.as_deref().unwrap_or_default(),
            )
            .await?
            .ok_or_else(|| FlowError::Internal(anyhow::anyhow!("participant vanished")))?;
            set_token(flow, &p, &hash).await?;
            return Ok((p, token));
        }
        Err(e) => return Err(e.into()),
    }
    let p = participant::by_code(&flow.pool, &new.code)
        .await?
        .expect("just inserted");
    Ok((p, token))
}

async fn set_token(flow: &Participation, p: &ParticipantRow, hash: &str) -> sqlx::Result<()> {
    let (id, hash) = (p.id, hash.to_string());
    flow.writer
        .run(move |c| Box::pin(async move { participant::set_token(c, id, &hash).await }))
        .await?;
    flow.participants.forget(&p.code);
    Ok(())
}

/// The participant with this code, if `token` is theirs.
pub async fn authorize(
    flow: &Participation,
    code: &str,
    token: Option<&str>,
) -> Result<ParticipantRow, FlowError> {
    let p = flow
        .participants
        .get(&flow.pool, code)
        .await?
        .ok_or_else(|| FlowError::NotFound(format!("no participant {code:?}")))?;
    match token {
        Some(token) if token_matches(token, &p.token_hash) => Ok(p),
        _ => Err(FlowError::Unauthorized),
    }
}
