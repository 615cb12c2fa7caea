//! Pauses that double from one try to the next up to a ceiling, with a log line now and then
//! while they last: how a worker waits out a coordinator or a robot that is not there.

use std::time::{Duration, Instant};

/// How often a wait that goes on says so.
const COMPLAIN_EVERY: Duration = Duration::from_secs(10);

pub struct Backoff {
    first: Duration,
    max: Duration,
    pause: Duration,
    last_complaint: Option<Instant>,
}

impl Backoff {
    pub fn new(first: Duration, max: Duration) -> Self {
        Self { first, max, pause: first, last_complaint: None }
    }

    /// Back to the first pause, after a try that got somewhere.
    pub fn reset(&mut self) {
        self.pause = self.first;
    }

    /// Sleeps the current pause and doubles it; calls `complaint` on the first wait and then
    /// at most every ten seconds.
    pub async fn wait(&mut self, complaint: impl FnOnce()) {
        if self.last_complaint.is_none_or(|t| t.elapsed() >= COMPLAIN_EVERY) {
            complaint();
            self.last_complaint = Some(Instant::now());
        }
        tokio::time::sleep(self.pause).await;
        self.pause = (self.pause * 2).min(self.max);
    }
}
