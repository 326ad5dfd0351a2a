//! The participant flow as a library, without HTTP: a real SQLite file, the writer and the
//! robots' learners, driven through `rili::participation` as `web` drives it.

use std::time::Duration;

use rili::db::participant::ParticipantRow;
use rili::participation::{
    self as flow, ChoiceRequest, EntryRequest, FlowConfig, FlowError, Participation, StateView,
};
use rili::study::Phase;
use rili::web::server;

use super::helpers::options;
use crate::poll::poll_async;

/// The flow over a fresh data directory with the tests' small study settings.
async fn fresh() -> (Participation, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let opts = options(dir.path().to_path_buf());
    let pool = server::open(&opts).await.unwrap();
    let agents = server::start_learners(&pool, &opts).await.unwrap();
    let writer = rili::db::writer::Writer::open(&rili::db::DataDir::new(&opts.data_dir).database())
        .await
        .unwrap();
    let config = FlowConfig {
        max_step: opts.max_step,
        seed: opts.seed,
        lockstep: false,
    };
    (Participation::new(pool, writer, agents, config), dir)
}

/// The state, once the robot of the current block can plan.
async fn ready(f: &Participation, p: &ParticipantRow) -> StateView {
    // Up to five minutes: pretraining shares the cores with whatever else runs.
    poll_async(
        Duration::from_secs(300),
        Duration::from_millis(20),
        async || {
            let v = flow::view(f, p).await.unwrap();
            v.waiting.is_none().then_some(v)
        },
    )
    .await
    .expect("the robot became ready within five minutes")
}

/// Hiding where the participant hid last (always within the longest move).
fn stay(v: &StateView) -> ChoiceRequest {
    ChoiceRequest {
        block: v.block.unwrap(),
        interaction: v.interaction.unwrap(),
        theta: Some(v.previous_theta.unwrap_or(0.5)),
        block_index: None,
        client_ms: None,
    }
}

async fn reread(f: &Participation, p: &ParticipantRow) -> ParticipantRow {
    rili::db::participant::by_code(&f.pool, &p.code)
        .await
        .unwrap()
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_participant_goes_from_consent_to_done_through_the_library() {
    let (f, _dir) = fresh().await;
    let (p, token) = flow::enter(&f, "tag", EntryRequest::default())
        .await
        .unwrap();
    assert_eq!(flow::view(&f, &p).await.unwrap().phase, Phase::Consent);
    let p = flow::authorize(&f, &p.code, Some(&token)).await.unwrap();
    let p = flow::consent(&f, &p, true).await.unwrap();
    let p = flow::proceed(&f, &p).await.unwrap();
    assert_eq!(flow::view(&f, &p).await.unwrap().phase, Phase::Practice);
    let (mut p, mut phases) = (p, vec![Phase::Practice]);
    loop {
        let v = ready(&f, &p).await;
        if phases.last() != Some(&v.phase) {
            phases.push(v.phase);
        }
        match v.phase {
            Phase::Done => break,
            Phase::Break => p = flow::proceed(&f, &p).await.unwrap(),
            _ => {
                let (result, _) = flow::submit_choice(&f, &p, stay(&v)).await.unwrap();
                assert_eq!(result.path.len(), 11, "the robot's 11 positions");
                p = reread(&f, &p).await;
            }
        }
    }
    assert_eq!(
        phases,
        [
            Phase::Practice,
            Phase::Block1,
            Phase::Break,
            Phase::Block2,
            Phase::Done
        ]
    );
    let done = flow::view(&f, &p).await.unwrap();
    assert!(done.completion_code.is_some());
    let stored: i64 = sqlx::query_scalar("select count(*) from interaction")
        .fetch_one(&f.pool)
        .await
        .unwrap();
    assert_eq!(stored, 1 + 6 + 6, "the practice and both blocks, each once");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_refusal_of_the_flow_is_its_own_error_and_stores_nothing() {
    let (f, _dir) = fresh().await;
    // An unknown study: NotFound.
    let err = flow::enter(&f, "nope", EntryRequest::default()).await;
    assert!(matches!(err, Err(FlowError::NotFound(_))), "{err:?}");
    // A label of more than 200 characters: Invalid.
    let long = EntryRequest {
        label: Some("x".repeat(201)),
        ..Default::default()
    };
    let err = flow::enter(&f, "tag", long).await;
    assert!(matches!(err, Err(FlowError::Invalid(_))), "{err:?}");
    let (p, _token) = flow::enter(&f, "tag", EntryRequest::default())
        .await
        .unwrap();
    // Another's token, or none: Unauthorized.
    let err = flow::authorize(&f, &p.code, Some("not-the-token")).await;
    assert!(matches!(err, Err(FlowError::Unauthorized)), "{err:?}");
    let err = flow::authorize(&f, &p.code, None).await;
    assert!(matches!(err, Err(FlowError::Unauthorized)), "{err:?}");
    // Continuing before consent: OutOfTurn.
    let err = flow::proceed(&f, &p).await;
    assert!(matches!(err, Err(FlowError::OutOfTurn(_))), "{err:?}");
    let p = flow::consent(&f, &p, true).await.unwrap();
    // Consenting again with the same answer (a retry): the same participant; with the other
    // answer: OutOfTurn.
    let again = flow::consent(&f, &p, true).await.unwrap();
    assert_eq!(again.phase, p.phase);
    let err = flow::consent(&f, &p, false).await;
    assert!(matches!(err, Err(FlowError::OutOfTurn(_))), "{err:?}");
    let p = flow::proceed(&f, &p).await.unwrap();
    let v = ready(&f, &p).await;
    // A blocks choice in tag: Invalid; a choice for a later interaction: OutOfTurn.
    let blocks_choice = ChoiceRequest {
        theta: None,
        block_index: Some(2),
        ..stay(&v)
    };
    let err = flow::submit_choice(&f, &p, blocks_choice).await;
    assert!(matches!(err, Err(FlowError::Invalid(_))), "{err:?}");
    let ahead = ChoiceRequest {
        interaction: 2,
        ..stay(&v)
    };
    let err = flow::submit_choice(&f, &p, ahead).await;
    assert!(matches!(err, Err(FlowError::OutOfTurn(_))), "{err:?}");
    let stored: i64 = sqlx::query_scalar("select count(*) from interaction")
        .fetch_one(&f.pool)
        .await
        .unwrap();
    assert_eq!(stored, 0);
    // The same choice twice is stored once and answered the same; another choice for it is
    // OutOfTurn.
    let (first, _) = flow::submit_choice(&f, &p, stay(&v)).await.unwrap();
    let (again, _) = flow::submit_choice(&f, &p, stay(&v)).await.unwrap();
    assert_eq!(first, again);
    let other = ChoiceRequest {
        theta: Some(0.6),
        ..stay(&v)
    };
    let err = flow::submit_choice(&f, &p, other).await;
    assert!(matches!(err, Err(FlowError::OutOfTurn(_))), "{err:?}");
    let stored: i64 = sqlx::query_scalar("select count(*) from interaction")
        .fetch_one(&f.pool)
        .await
        .unwrap();
    assert_eq!(stored, 1);
    // In block 1, a move past the longest one allowed: Invalid, and nothing stored.
    let p = reread(&f, &p).await;
    let v = ready(&f, &p).await;
    assert_eq!(v.phase, Phase::Block1);
    flow::submit_choice(&f, &p, stay(&v)).await.unwrap();
    let v = ready(&f, &p).await;
    let far = ChoiceRequest {
        theta: Some(v.previous_theta.unwrap() + 3.0),
        ..stay(&v)
    };
    let err = flow::submit_choice(&f, &p, far).await;
    assert!(matches!(err, Err(FlowError::Invalid(_))), "{err:?}");
    let stored: i64 = sqlx::query_scalar("select count(*) from interaction")
        .fetch_one(&f.pool)
        .await
        .unwrap();
    assert_eq!(stored, 2);
}
