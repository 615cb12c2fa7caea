//! What the dashboard knows of a campaign: its latest status (every run's progress and best
//! fitness), and the boards of the runs whose pages were visited, each made on the first visit
//! and followed from then on.

use crate::board::Board;
use crate::replays::Replays;
use gaitfarm_protocol::run_stream::CampaignStatus;
use gaitfarm_protocol::{CampaignId, RunId, keys};
use std::collections::HashMap;
use std::sync::Arc;
use tokio::sync::{Mutex, watch};
use zenoh::Session;

/// A run's page: its board and its replays.
#[derive(Clone)]
pub struct RunPage {
    pub board: Board,
    pub replays: Replays,
}

/// A run's page and the task that keeps its board up to date.
type Followed = (RunPage, tokio::task::JoinHandle<()>);

#[derive(Clone)]
pub struct Campaign {
    session: Session,
    pub status: watch::Receiver<Option<CampaignStatus>>,
    pages: Arc<Mutex<HashMap<RunId, Followed>>>,
    _subscriber: Arc<zenoh::pubsub::Subscriber<()>>,
}

/// The most run pages followed at once; a campaign plans at most a thousand runs.
const MAX_PAGES: usize = 1000;

impl Campaign {
    pub async fn follow(session: Session, campaign: &CampaignId) -> anyhow::Result<Self> {
        let (sender, status) = watch::channel(None);
        let subscriber = session
            .declare_subscriber(keys::campaign_status(campaign))
            .callback(move |sample| {
                if let Ok(status) = serde_json::from_slice::<CampaignStatus>(&sample.payload().to_bytes()) {
                    sender.send_replace(Some(status));
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot follow campaign {campaign}: {e}"))?;
        Ok(Self { session, status, pages: Arc::default(), _subscriber: Arc::new(subscriber) })
    }

    /// The page of `run`, made and followed on the first visit. Only runs the campaign's status
    /// names have one.
    pub async fn page(&self, run: &str) -> Option<RunPage> {
        let known = self.status.borrow().as_ref().is_some_and(|s| s.runs.iter().any(|r| r.status.run == run));
        let run = RunId::new(run).ok().filter(|_| known)?;
        let mut pages = self.pages.lock().await;
        if let Some((page, _)) = pages.get(&run) {
            return Some(page.clone());
        }
        if pages.len() >= MAX_PAGES {
            return None;
        }
        match crate::follow_run(&self.session, &run).await {
            Ok((board, following)) => {
                let page = RunPage { board, replays: Replays::default() };
                pages.insert(run, (page.clone(), following));
                Some(page)
            }
            Err(error) => {
                tracing::warn!(%error, %run, "cannot follow the run for its page");
                None
            }
        }
    }
}
