//! More writes than the server takes: the writer's queue is bounded, and a choice that finds it
//! full gets 503 with `Retry-After` and changes nothing; sent again later, it is stored once.

use std::time::Duration;

use rili::db::writer::QUEUE_CAPACITY;
use serde_json::json;

use super::helpers::TestApp;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_choice_that_finds_the_write_queue_full_gets_503_and_is_stored_once_when_sent_again() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("tag", json!({})).await;
    let state = app.start_playing(&p).await;
    let choice = TestApp::choice_for(&state, 1.0);
    let writer = app.server.as_ref().unwrap().state.flow.writer.clone();

    // Hold the writer busy, then fill its queue to the brim with writes that do nothing.
    let (release, held) = tokio::sync::oneshot::channel::<()>();
    let busy = {
        let writer = writer.clone();
        tokio::spawn(async move {
            writer
                .run(move |_| {
                    Box::pin(async move {
                        let _ = held.await;
                        Ok(())
                    })
                })
                .await
        })
    };
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut queued = Vec::new();
    for _ in 0..QUEUE_CAPACITY {
        let writer = writer.clone();
        queued.push(tokio::spawn(async move {
            writer.run(|_| Box::pin(async { Ok(()) })).await
        }));
    }
    tokio::time::sleep(Duration::from_millis(200)).await;

    let res = app
        .client
        .post(app.url(&format!("/api/participants/{}/choices", p.code)))
        .bearer_auth(&p.token)
        .json(&choice)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status().as_u16(), 503);
    assert_eq!(res.headers()["retry-after"], "1");
    let body: serde_json::Value = res.json().await.unwrap();
    assert!(body["error"].as_str().unwrap().contains("busy"), "{body}");
    assert_eq!(app.count("select count(*) from interaction").await, 0);

    // The writer catches up; the same choice sent again is stored, once.
    release.send(()).unwrap();
    busy.await.unwrap().unwrap();
    for q in queued {
        q.await.unwrap().unwrap();
    }
    let (s, v) = app.call(&p, "choices", choice.clone()).await;
    assert_eq!(s, 200, "{v}");
    let (s, again) = app.call(&p, "choices", choice).await;
    assert_eq!(s, 200);
    assert_eq!(again["result"], v["result"]);
    assert_eq!(app.count("select count(*) from interaction").await, 1);
    assert_eq!(v["state"]["interaction"], 2);
}
