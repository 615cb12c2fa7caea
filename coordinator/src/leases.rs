//! Which open jobs are waiting and which are leased, to whom and until when. A job whose
//! worker vanished or whose deadline passed goes back to the front of the queue.
//!
//! Every lease of an open job is remembered with its worker, so that a result is taken only
//! from a worker that holds or held a lease on its job. A lease number is drawn from the
//! operating system's randomness and travels only in the reply to the worker that asked, so
//! another session cannot guess it: naming a worker in a result is not enough to speak for it.

use gaitfarm_protocol::ClientId;
use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
struct Held {
    worker: ClientId,
    deadline: Instant,
}

#[derive(Debug, Default)]
pub struct Leases {
    waiting: VecDeque<String>,
    held: HashMap<String, Held>,
    /// Leases handed out per job, in this coordinator's lifetime.
    attempts: HashMap<String, u32>,
    /// Every lease of each open job, this coordinator's and those restored from the store.
    granted: HashMap<String, Vec<(u64, ClientId)>>,
}

/// A job handed to a worker.
#[derive(Debug, Clone, PartialEq)]
pub struct Granted {
    pub job_id: String,
    pub lease: u64,
}

impl Leases {
    /// A fresh table for a generation's open jobs, in the order they are to be handed out.
    pub fn open(&mut self, jobs: impl IntoIterator<Item = String>) {
        self.waiting = jobs.into_iter().collect();
        self.held.clear();
        self.attempts.clear();
        self.granted.clear();
    }

    /// The next job for `worker`. A worker asks only when it holds no job, so one still leased
    /// to it was lost on the way (the reply never reached it, or it restarted): that job goes
    /// back to the front first, and the worker gets it again at once rather than idling until
    /// its lease runs out. Its first lease still speaks for it.
    pub fn grant(&mut self, worker: &ClientId, now: Instant, duration: Duration) -> Option<Granted> {
        self.take_back(|held| held.worker == *worker);
        let job_id = self.waiting.pop_front()?;
        self.held.insert(job_id.clone(), Held { worker: worker.clone(), deadline: now + duration });
        *self.attempts.entry(job_id.clone()).or_default() += 1;
        let lease = rand::random::<u64>();
        self.granted.entry(job_id.clone()).or_default().push((lease, worker.clone()));
        Some(Granted { job_id, lease })
    }

    /// Takes back a grant that could not be recorded: the job waits again at the front.
    pub fn revoke(&mut self, granted: &Granted) {
        if let Some(leases) = self.granted.get_mut(&granted.job_id) {
            leases.retain(|(lease, _)| *lease != granted.lease);
        }
        self.requeue(&granted.job_id);
    }

    /// Remembers a lease an earlier coordinator of this run handed out (from the store), so
    /// that its worker's result is still taken.
    pub fn restore(&mut self, job_id: &str, lease: u64, worker: ClientId) {
        if self.is_open(job_id) {
            self.granted.entry(job_id.to_owned()).or_default().push((lease, worker));
        }
    }

    /// Whether `worker` holds or held lease `lease` on the open job `job_id`.
    pub fn was_granted(&self, job_id: &str, lease: u64, worker: &ClientId) -> bool {
        self.granted.get(job_id).is_some_and(|leases| leases.iter().any(|(l, w)| *l == lease && w == worker))
    }

    /// Whether the job is open (waiting or leased).
    pub fn is_open(&self, job_id: &str) -> bool {
        self.held.contains_key(job_id) || self.waiting.iter().any(|j| j == job_id)
    }

    /// How many leases the job has taken so far (at least 1), as [`Leases::close`] will say.
    pub fn attempts(&self, job_id: &str) -> u32 {
        self.attempts.get(job_id).copied().unwrap_or(0).max(1)
    }

    /// Closes a job whose result is committed; returns how many leases it took (at least 1).
    pub fn close(&mut self, job_id: &str) -> u32 {
        self.held.remove(job_id);
        self.waiting.retain(|j| j != job_id);
        self.granted.remove(job_id);
        self.attempts.remove(job_id).unwrap_or(0).max(1)
    }

    /// Gives a job back to the queue (its result was refused).
    pub fn requeue(&mut self, job_id: &str) {
        if self.held.remove(job_id).is_some() {
            self.waiting.push_front(job_id.to_owned());
        }
    }

    /// Requeues every job held by a worker that vanished; returns them.
    pub fn worker_gone(&mut self, worker: &ClientId) -> Vec<String> {
        self.take_back(|held| held.worker == *worker)
    }

    /// Requeues every job whose lease has expired; returns them.
    pub fn expire(&mut self, now: Instant) -> Vec<String> {
        self.take_back(|held| held.deadline <= now)
    }

    fn take_back(&mut self, lost: impl Fn(&Held) -> bool) -> Vec<String> {
        let mut jobs: Vec<String> = self.held.iter().filter(|(_, h)| lost(h)).map(|(j, _)| j.clone()).collect();
        jobs.sort();
        for job in jobs.iter().rev() {
            self.held.remove(job);
            self.waiting.push_front(job.clone());
        }
        jobs
    }

    pub fn waiting(&self) -> usize {
        self.waiting.len()
    }

    /// Every leased job and its holder, in job order.
    pub fn holders(&self) -> Vec<(String, ClientId)> {
        let mut holders: Vec<_> = self.held.iter().map(|(job, h)| (job.clone(), h.worker.clone())).collect();
        holders.sort();
        holders
    }

    pub fn held(&self) -> usize {
        self.held.len()
    }
}

/// Why a result from a worker that holds no lease on its job is refused.
pub fn not_a_lease_holder(result: &gaitfarm_protocol::worker_to_coordinator::JobResult) -> String {
    format!(
        "{} holds no lease {} on {}: only a worker that leased a job may hand it in",
        result.worker, result.lease, result.job_id
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lost_jobs_go_back_to_the_front() {
        let (a, b) = (ClientId::new("a").unwrap(), ClientId::new("b").unwrap());
        let mut leases = Leases::default();
        leases.open(["j1", "j2", "j3"].map(String::from));
        let now = Instant::now();
        let minute = Duration::from_secs(60);
        assert_eq!(leases.grant(&a, now, minute).unwrap().job_id, "j1");
        assert_eq!(leases.grant(&b, now, Duration::from_secs(1)).unwrap().job_id, "j2");
        assert_eq!(leases.worker_gone(&a), vec!["j1".to_owned()]);
        assert_eq!(leases.expire(now + Duration::from_secs(2)), vec!["j2".to_owned()]);
        let again = leases.grant(&b, now, minute).unwrap();
        assert_eq!(again.job_id, "j2");
        assert!(leases.is_open("j1") && leases.is_open("j2"));
        assert_eq!(leases.close("j2"), 2, "j2 was leased twice");
        assert!(!leases.is_open("j2"));
        assert_eq!((leases.waiting(), leases.held()), (2, 0));
    }

    #[test]
    fn a_worker_that_asks_again_gets_the_job_it_never_received() {
        let (a, b) = (ClientId::new("a").unwrap(), ClientId::new("b").unwrap());
        let mut leases = Leases::default();
        leases.open(["j1", "j2", "j3"].map(String::from));
        let (now, minute) = (Instant::now(), Duration::from_secs(60));
        let lost = leases.grant(&a, now, minute).unwrap();
        assert_eq!(leases.grant(&b, now, minute).unwrap().job_id, "j2");
        // a's reply was lost: it asks again and gets j1 again, under a new lease.
        let again = leases.grant(&a, now, minute).unwrap();
        assert_eq!(again.job_id, "j1");
        assert_ne!(again.lease, lost.lease);
        assert!(leases.was_granted("j1", lost.lease, &a), "the lost lease's result is still taken");
        assert_eq!((leases.waiting(), leases.held()), (1, 2), "j3 waits; j1 and j2 are held, once each");
        assert_eq!(leases.close("j1"), 2);
    }

    #[test]
    fn only_a_lease_holder_speaks_for_a_job() {
        let (a, b) = (ClientId::new("a").unwrap(), ClientId::new("b").unwrap());
        let mut leases = Leases::default();
        leases.open(["j1", "j2"].map(String::from));
        let now = Instant::now();
        let first = leases.grant(&a, now, Duration::from_secs(1)).unwrap();
        assert_eq!(leases.expire(now + Duration::from_secs(2)), vec!["j1".to_owned()]);
        let second = leases.grant(&b, now, Duration::from_secs(60)).unwrap();
        assert_eq!(second.job_id, "j1");
        assert_ne!(first.lease, second.lease, "a new lease number");
        assert!(leases.was_granted("j1", first.lease, &a), "an earlier holder still speaks for it");
        assert!(leases.was_granted("j1", second.lease, &b));
        assert!(!leases.was_granted("j1", first.lease, &b), "a lease is its own worker's");
        assert!(!leases.was_granted("j1", second.lease.wrapping_add(1), &b), "a made-up number is nobody's");
        leases.restore("j2", 7, a.clone());
        assert!(leases.was_granted("j2", 7, &a), "a lease from the store counts");
        leases.close("j1");
        assert!(!leases.was_granted("j1", second.lease, &b), "a closed job has no holders");
        let j2 = leases.grant(&a, now, Duration::from_secs(60)).unwrap();
        leases.revoke(&j2);
        assert!(!leases.was_granted("j2", j2.lease, &a) && leases.waiting() == 1);
    }
}
