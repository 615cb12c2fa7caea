//! The dashboard's HTTP side: the page and its script (in the binary: no build step, nothing
//! fetched from the internet), the run's events as server-sent events, and replays.

use crate::board::{Board, Event};
use crate::replays::{ReplayError, Replays};
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{self, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use futures_util::stream::{self, Stream, StreamExt};
use std::convert::Infallible;

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("page.js");

#[derive(Clone)]
struct App {
    board: Board,
    replays: Replays,
}

pub fn router(board: Board) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/page.js", get(|| async { ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8")], SCRIPT) }))
        .route("/events", get(events))
        .route("/api/replay/{seq}", get(replay))
        .route("/api/replay/{seq}/image/{index}", get(image))
        .with_state(App { board, replays: Replays::default() })
}

fn sse_event(event: &Event) -> sse::Event {
    let data = serde_json::to_string(event).unwrap_or_else(|_| "{}".into());
    sse::Event::default().event(event.name()).data(data)
}

/// Everything so far, then every change. A browser too slow to keep up is cut off, and its
/// `EventSource` reconnects and starts again from a snapshot.
async fn events(State(app): State<App>) -> Sse<impl Stream<Item = Result<sse::Event, Infallible>>> {
    let (snapshot, receiver) = app.board.subscribe();
    let live = stream::unfold(receiver, |mut receiver| async move {
        let event = receiver.recv().await.ok()?;
        Some((event, receiver))
    });
    let all = stream::iter(snapshot).chain(live).map(|event| Ok(sse_event(&event)));
    Sse::new(all).keep_alive(KeepAlive::default())
}

fn refused(error: ReplayError) -> Response {
    let status = match error {
        ReplayError::Unknown(_) => StatusCode::NOT_FOUND,
        ReplayError::NoJob(_) => StatusCode::UNPROCESSABLE_ENTITY,
        ReplayError::NoConfig => StatusCode::SERVICE_UNAVAILABLE,
        ReplayError::Failed(_) => StatusCode::INTERNAL_SERVER_ERROR,
    };
    (status, error.to_string()).into_response()
}

async fn replay_of(app: &App, seq: u64) -> Result<std::sync::Arc<gaitfarm_report::replay::Replay>, Response> {
    let (evaluation, config) = app.board.evaluation_and_config(seq);
    app.replays.get(seq, evaluation, config).await.map_err(refused)
}

/// A pose as [x mm, y mm, heading rad].
fn pose(p: &gaitfarm_protocol::sensors::Pose2) -> [f64; 3] {
    [p.x_mm, p.y_mm, p.theta_rad]
}

async fn replay(State(app): State<App>, Path(seq): Path<u64>) -> Response {
    let replay = match replay_of(&app, seq).await {
        Ok(replay) => replay,
        Err(response) => return response,
    };
    let frames: Vec<serde_json::Value> = replay
        .trajectory
        .iter()
        .map(|r| {
            serde_json::json!({
                "t": r.t_s,
                "part": r.part,
                "target": pose(&r.target),
                "path": pose(&r.on_path),
                "estimate": r.estimate.as_ref().map(pose),
                "truth": pose(&r.truth),
            })
        })
        .collect();
    let image_times: Vec<f64> = replay.images.iter().map(|(t, _)| *t).collect();
    Json(serde_json::json!({
        "seq": seq,
        "outcome": replay.outcome,
        "frames": frames,
        "image_times": image_times,
    }))
    .into_response()
}

async fn image(State(app): State<App>, Path((seq, index)): Path<(u64, usize)>) -> Response {
    let replay = match replay_of(&app, seq).await {
        Ok(replay) => replay,
        Err(response) => return response,
    };
    match replay.images.get(index) {
        Some((_, png)) => ([(header::CONTENT_TYPE, "image/png")], png.clone()).into_response(),
        None => (StatusCode::NOT_FOUND, format!("replay {seq} has {} images", replay.images.len())).into_response(),
    }
}
