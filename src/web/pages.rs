//! HTML pages (askama templates) and the static files they load.

use askama::Template;
use axum::extract::{Path, Query, State};
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};

use super::AppState;
use super::error::ApiError;
use crate::db::study::{self, StudyRow};
use crate::study::Game;

/// Renders a template into a response; a template error is a 500.
fn render(t: &impl Template) -> Response {
    match t.render() {
        Ok(html) => Html(html).into_response(),
        Err(e) => ApiError::Internal(e.into()).into_response(),
    }
}

/// The list of studies.
#[derive(Template)]
#[template(path = "index.html")]
pub struct IndexPage {
    /// Every study.
    pub studies: Vec<StudyRow>,
}

/// The participant's page of one study; `static/study.js` drives every phase.
#[derive(Template)]
#[template(path = "study.html")]
pub struct StudyPage {
    /// The study's slug.
    pub slug: String,
    /// `tag` or `blocks`.
    pub game: Game,
    /// The page title.
    pub title: String,
    /// The entry query (Prolific ids, label) as JSON, safe to embed in a script element.
    pub query_json: String,
}

/// `GET /`
pub async fn index(State(state): State<AppState>) -> Result<Response, ApiError> {
    let studies = study::all(&state.flow.pool).await?;
    Ok(render(&IndexPage { studies }))
}

/// The entry query parameters a recruitment platform or an experimenter may send.
#[derive(Debug, Default, serde::Deserialize, serde::Serialize)]
pub struct EntryQuery {
    /// Prolific's participant id.
    #[serde(rename = "PROLIFIC_PID", skip_serializing_if = "Option::is_none")]
    pub prolific_pid: Option<String>,
    /// Prolific's study id.
    #[serde(rename = "STUDY_ID", skip_serializing_if = "Option::is_none")]
    pub study_id: Option<String>,
    /// Prolific's session id.
    #[serde(rename = "SESSION_ID", skip_serializing_if = "Option::is_none")]
    pub session_id: Option<String>,
    /// A label of the experimenter's choosing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

/// `GET /s/{study}`
pub async fn enter_study(
    State(state): State<AppState>,
    Path(slug): Path<String>,
    Query(query): Query<EntryQuery>,
) -> Result<Response, ApiError> {
    let Some(study) = study::by_slug(&state.flow.pool, &slug).await? else {
        return Ok((
            StatusCode::NOT_FOUND,
            Html(format!("<h1>No study named {}</h1>", escape(&slug))),
        )
            .into_response());
    };
    // Inside a script element `</script>` or `<!--` would confuse the HTML parser: JSON
    // strings may escape every `<`, `>` and `&` as \u escapes instead.
    let query_json = serde_json::to_string(&query)
        .map_err(anyhow::Error::from)?
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026");
    let title = match study.game {
        Game::Tag => "Tag with a robot",
        Game::Blocks => "Build a tower with a robot",
    };
    Ok(render(&StudyPage {
        slug: study.slug,
        game: study.game,
        title: title.to_string(),
        query_json,
    }))
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `GET /static/{file}`: the pages' scripts and styles, embedded in the binary.
pub async fn static_file(Path(file): Path<String>) -> Response {
    let (body, kind) = match file.as_str() {
        "study.js" => (include_str!("../../static/study.js"), "text/javascript"),
        "tag.js" => (include_str!("../../static/tag.js"), "text/javascript"),
        "blocks.js" => (include_str!("../../static/blocks.js"), "text/javascript"),
        "animate.js" => (include_str!("../../static/animate.js"), "text/javascript"),
        "style.css" => (include_str!("../../static/style.css"), "text/css"),
        _ => return ApiError::NotFound(format!("no static file {file:?}")).into_response(),
    };
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}
