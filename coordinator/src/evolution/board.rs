//! The evolution run as the service's [`Board`]: what it leases, takes and publishes.

use super::run::{Run, RunError, Submitted};
use crate::service::{Board, Published, Stream, json};
use gaitfarm_protocol::ClientId;
use gaitfarm_protocol::coordinator_to_worker::LeaseReply;
use gaitfarm_protocol::run_stream::{Rejections, RunStatus};
use gaitfarm_protocol::worker_to_coordinator::JobResult;
use gaitfarm_scoring::settings::Settings;
use std::time::Instant;

impl Board for Run {
    type Error = RunError;

    fn lease(&mut self, worker: &ClientId, now: Instant) -> Result<LeaseReply<Settings>, RunError> {
        Run::lease(self, worker, now)
    }
    fn submit(&mut self, _run: &str, result: &JobResult) -> Result<Published, RunError> {
        let Submitted { reply, committed, generation, store_failed } = Run::submit(self, result)?;
        let mut messages = Vec::new();
        if let Some(evaluation) = &committed {
            messages.push((Stream::Evaluations, json(evaluation)));
        }
        messages.extend(generation.iter().map(|summary| (Stream::Generations, json(summary))));
        Ok(Published { reply, messages, store_failed })
    }
    fn recover(&mut self) -> Result<Vec<(Stream, Vec<u8>)>, RunError> {
        let generation = Run::recover(self)?;
        Ok(generation.iter().map(|summary| (Stream::Generations, json(summary))).collect())
    }
    fn rejections(&mut self) -> &mut Rejections {
        &mut self.rejected
    }
    fn worker_gone(&mut self, worker: &ClientId) -> Vec<String> {
        Run::worker_gone(self, worker)
    }
    fn expire(&mut self, now: Instant) -> Vec<String> {
        Run::expire(self, now)
    }
    fn is_finished(&self) -> bool {
        Run::is_finished(self)
    }
    fn status_json(&self, run: &str, paused: Option<&str>) -> Vec<u8> {
        json(&RunStatus { paused: paused.map(String::from), ..self.status(run) })
    }
    fn history_json(&self, run: &str, from: u64) -> Result<Vec<u8>, RunError> {
        Ok(json(&self.history(run, from)?))
    }
}
