//! The dashboard's HTTP side: the pages and their scripts (in the binary: no build step,
//! nothing fetched from the internet), a run's events and a campaign's as server-sent events,
//! and replays. A campaign's dashboard serves each run's page under `/run/RUN/`, the same page
//! as a run's own dashboard serves at `/`.

use crate::board::{Board, Event};
use crate::campaign::{Campaign, RunPage};
use crate::replays::{ReplayError, Replays};
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{self, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::get;
use axum::{Json, Router};
use futures_util::stream::{self, Stream, StreamExt};
use gaitfarm_protocol::gait_params::{GENE_BOUNDS, GENE_NAMES};
use std::convert::Infallible;

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("page.js");
const CAMPAIGN_PAGE: &str = include_str!("campaign.html");
const CAMPAIGN_SCRIPT: &str = include_str!("campaign.js");

fn script(text: &'static str) -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8")], text)
}

/// A run's dashboard at `/`.
pub fn run_router(board: Board) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/page.js", get(|| async { script(SCRIPT) }))
        .route("/genes", get(genes))
        .route("/events", get(|State(page): State<RunPage>| async move { run_events(&page) }))
        .route(
            "/api/replay/{seq}",
            get(|State(page): State<RunPage>, Path(seq): Path<u64>| async move { replay(&page, seq).await }),
        )
        .route(
            "/api/replay/{seq}/image/{index}",
            get(|State(page): State<RunPage>, Path((seq, index)): Path<(u64, usize)>| async move {
                image(&page, seq, index).await
            }),
        )
        .with_state(RunPage { board, replays: Replays::default() })
}

/// A campaign's dashboard: its page at `/`, each run's under `/run/RUN/`.
pub fn campaign_router(campaign: Campaign) -> Router {
    Router::new()
        .route("/", get(|| async { Html(CAMPAIGN_PAGE) }))
        .route("/campaign.js", get(|| async { script(CAMPAIGN_SCRIPT) }))
        .route("/events", get(campaign_events))
        .route("/run/{run}", get(|Path(run): Path<String>| async move { Redirect::permanent(&format!("/run/{run}/")) }))
        .route(
            "/run/{run}/",
            get(|State(c): State<Campaign>, Path(run): Path<String>| async move {
                match c.page(&run).await {
                    Some(_) => Html(PAGE).into_response(),
                    None => no_such_run(&run),
                }
            }),
        )
        .route("/run/{run}/page.js", get(|| async { script(SCRIPT) }))
        .route("/run/{run}/genes", get(genes))
        .route(
            "/run/{run}/events",
            get(|State(c): State<Campaign>, Path(run): Path<String>| async move {
                match c.page(&run).await {
                    Some(page) => run_events(&page).into_response(),
                    None => no_such_run(&run),
                }
            }),
        )
        .route(
            "/run/{run}/api/replay/{seq}",
            get(|State(c): State<Campaign>, Path((run, seq)): Path<(String, u64)>| async move {
                match c.page(&run).await {
                    Some(page) => replay(&page, seq).await,
                    None => no_such_run(&run),
                }
            }),
        )
        .route(
            "/run/{run}/api/replay/{seq}/image/{index}",
            get(|State(c): State<Campaign>, Path((run, seq, index)): Path<(String, u64, usize)>| async move {
                match c.page(&run).await {
                    Some(page) => image(&page, seq, index).await,
                    None => no_such_run(&run),
                }
            }),
        )
        .with_state(campaign)
}

fn no_such_run(run: &str) -> Response {
    let run: String = run.chars().take(80).collect();
    (StatusCode::NOT_FOUND, format!("the campaign has no run {run:?}")).into_response()
}

/// The genes' names and bounds, and the known set's genes, for the page's table of genes.
async fn genes() -> Json<serde_json::Value> {
    Json(serde_json::json!({
        "names": GENE_NAMES,
        "bounds": GENE_BOUNDS,
        "known": gaitfarm_protocol::known_gait::known_gait().genes(),
    }))
}

fn sse_event(event: &Event) -> sse::Event {
    let data = serde_json::to_string(event).unwrap_or_else(|_| "{}".into());
    sse::Event::default().event(event.name()).data(data)
}

/// Everything so far, then every change. A browser too slow to keep up is cut off, and its
/// `EventSource` reconnects and starts again from a snapshot.
fn run_events(page: &RunPage) -> Sse<impl Stream<Item = Result<sse::Event, Infallible>> + use<>> {
    let (snapshot, receiver) = page.board.subscribe();
    let live = stream::unfold(receiver, |mut receiver| async move {
        let event = receiver.recv().await.ok()?;
        Some((event, receiver))
    });
    let all = stream::iter(snapshot).chain(live).map(|event| Ok(sse_event(&event)));
    Sse::new(all).keep_alive(KeepAlive::default())
}

/// The campaign's status now, then each new one.
async fn campaign_events(State(campaign): State<Campaign>) -> Sse<impl Stream<Item = Result<sse::Event, Infallible>>> {
    let statuses = stream::unfold((campaign.status.clone(), true), |(mut receiver, first)| async move {
        if !first {
            receiver.changed().await.ok()?;
        }
        let status = receiver.borrow_and_update().clone();
        Some((status, (receiver, false)))
    });
    let events = statuses.filter_map(|status| async move {
        let data = serde_json::to_string(&status?).ok()?;
        Some(Ok(sse::Event::default().event("campaign").data(data)))
    });
    Sse::new(events).keep_alive(KeepAlive::default())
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

async fn replay_of(page: &RunPage, seq: u64) -> Result<std::sync::Arc<gaitfarm_report::replay::Replay>, Response> {
    let (evaluation, config) = page.board.evaluation_and_config(seq);
    page.replays.get(seq, evaluation, config).await.map_err(refused)
}

/// A pose as [x mm, y mm, heading rad].
fn pose(p: &gaitfarm_protocol::sensors::Pose2) -> [f64; 3] {
    [p.x_mm, p.y_mm, p.theta_rad]
}

async fn replay(page: &RunPage, seq: u64) -> Response {
    let replay = match replay_of(page, seq).await {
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

async fn image(page: &RunPage, seq: u64, index: usize) -> Response {
    let replay = match replay_of(page, seq).await {
        Ok(replay) => replay,
        Err(response) => return response,
    };
    match replay.images.get(index) {
        Some((_, png)) => ([(header::CONTENT_TYPE, "image/png")], png.clone()).into_response(),
        None => (StatusCode::NOT_FOUND, format!("replay {seq} has {} images", replay.images.len())).into_response(),
    }
}
