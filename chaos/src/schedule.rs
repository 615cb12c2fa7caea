//! The chaos run's faults, drawn up front from a seed: the same seed gives the same faults at
//! the same moments. Kinds come from a shuffled deck, so each kind strikes once in every five
//! faults; targets are drawn among those free at that moment.

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// SIGKILL of a process, which its supervisor starts again.
    Kill,
    /// SIGSTOP of a process, SIGCONT after the fault's duration.
    Freeze,
    /// A worker host's link down, up again after the duration.
    Cut,
    /// A worker host's link slowed by a delay each way.
    Delay,
    /// A worker host's link losing a share of its packets each way.
    Loss,
}

pub const KINDS: [Kind; 5] = [Kind::Kill, Kind::Freeze, Kind::Cut, Kind::Delay, Kind::Loss];

/// The farm's processes, by their names in the logs: the router host's router and
/// coordinator, and each worker host's robot-sim and worker.
pub fn processes() -> Vec<&'static str> {
    let hosts = super::hosts::HOST_PROCESSES.iter().flat_map(|&(robot_sim, worker)| [robot_sim, worker]);
    ["router", "coordinator"].into_iter().chain(hosts).collect()
}

/// A process is struck at most once in this long: its supervisor allows six restarts a minute.
const SAME_PROCESS_SPACING: Duration = Duration::from_secs(20);

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fault {
    /// From the start of the run.
    #[serde(serialize_with = "seconds")]
    pub at: Duration,
    pub kind: Kind,
    /// A process of [`processes`] (kill, freeze) or a worker host, 0 or 1 (cut, delay, loss).
    pub target: Target,
    /// How long it lasts (nothing for a kill).
    #[serde(serialize_with = "seconds")]
    pub lasts: Duration,
    /// The delay in milliseconds, or the loss in percent; nothing for the others.
    pub amount: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Target {
    Process(&'static str),
    Host(usize),
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let target = match self.target {
            Target::Process(name) => name.to_owned(),
            Target::Host(i) => format!("host {}'s link", super::hosts::HOST_LETTERS[i]),
        };
        let lasts = self.lasts.as_secs_f64();
        match self.kind {
            Kind::Kill => write!(f, "kill {target}"),
            Kind::Freeze => write!(f, "freeze {target} for {lasts:.1} s"),
            Kind::Cut => write!(f, "cut {target} for {lasts:.1} s"),
            Kind::Delay => write!(f, "delay {target} by {} ms for {lasts:.1} s", self.amount),
            Kind::Loss => write!(f, "lose {} % on {target} for {lasts:.1} s", self.amount),
        }
    }
}

fn seconds<S: serde::Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64((d.as_secs_f64() * 1000.0).round() / 1000.0)
}

/// Faults over `length`, one every `mean_gap` on average (uniformly 0.5 to 1.5 times it).
pub fn draw(seed: u64, length: Duration, mean_gap: Duration) -> Vec<Fault> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut faults = Vec::new();
    let mut deck: Vec<Kind> = Vec::new();
    // When each target is free again.
    let mut free_at: BTreeMap<(Kind, Target), Duration> = BTreeMap::new();
    let mut at = Duration::ZERO;
    loop {
        at += mean_gap.mul_f64(rng.random_range(0.5..1.5));
        if at >= length {
            return faults;
        }
        if deck.is_empty() {
            deck = KINDS.to_vec();
            deck.shuffle(&mut rng);
        }
        let Some(kind) = deck.pop() else { continue };
        let targets: Vec<Target> = match kind {
            Kind::Kill | Kind::Freeze => processes().into_iter().map(Target::Process).collect(),
            Kind::Cut | Kind::Delay | Kind::Loss => (0..super::hosts::WORKER_HOSTS).map(Target::Host).collect(),
        };
        // A process's kills and freezes share one clock: a frozen one is not killed.
        let clock = |target: Target| match target {
            Target::Process(_) => (Kind::Kill, target),
            Target::Host(_) => (kind, target),
        };
        let free: Vec<Target> =
            targets.into_iter().filter(|&t| free_at.get(&clock(t)).is_none_or(|&f| f <= at)).collect();
        let Some(&target) = free.choose(&mut rng) else { continue };
        let (lasts, amount) = match kind {
            Kind::Kill => (Duration::ZERO, 0.0),
            Kind::Freeze | Kind::Cut => (Duration::from_secs_f64(rng.random_range(1.0..30.0)), 0.0),
            Kind::Delay => {
                (Duration::from_secs_f64(rng.random_range(5.0..60.0)), rng.random_range(10.0..300.0_f64).round())
            }
            Kind::Loss => {
                (Duration::from_secs_f64(rng.random_range(5.0..60.0)), rng.random_range(1.0..10.0_f64).round())
            }
        };
        let spacing = if matches!(target, Target::Process(_)) { SAME_PROCESS_SPACING } else { Duration::ZERO };
        free_at.insert(clock(target), at + lasts.max(spacing));
        faults.push(Fault { at, kind, target, lasts, amount });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOUR: Duration = Duration::from_secs(3600);
    const GAP: Duration = Duration::from_secs(10);

    #[test]
    fn the_same_seed_draws_the_same_faults_and_another_seed_others() {
        assert_eq!(draw(7, HOUR, GAP), draw(7, HOUR, GAP));
        assert_ne!(draw(7, HOUR, GAP), draw(8, HOUR, GAP));
    }

    #[test]
    fn every_kind_strikes_within_five_faults_and_often_in_an_hour() {
        // Five gaps are at most 75 s.
        let first = draw(1, Duration::from_secs(75), GAP);
        for kind in KINDS {
            assert!(first.iter().any(|f| f.kind == kind), "{kind:?} missing from the first 75 s");
        }
        let hour = draw(1, HOUR, GAP);
        for kind in KINDS {
            let n = hour.iter().filter(|f| f.kind == kind).count();
            assert!(n > 40, "{kind:?}: {n} in an hour");
        }
        for process in processes() {
            assert!(hour.iter().any(|f| f.target == Target::Process(process)), "{process} never struck");
        }
    }

    #[test]
    fn a_process_is_struck_again_only_once_free_and_twenty_seconds_on() {
        let hour = draw(3, HOUR, Duration::from_secs(2));
        for process in processes() {
            let strikes: Vec<&Fault> = hour.iter().filter(|f| f.target == Target::Process(process)).collect();
            for pair in strikes.windows(2) {
                let free = pair[0].at + pair[0].lasts.max(SAME_PROCESS_SPACING);
                assert!(pair[1].at >= free, "{process} struck at {:?} while busy until {free:?}", pair[1].at);
            }
        }
    }

    #[test]
    fn amounts_and_durations_stay_in_their_ranges() {
        for fault in draw(5, HOUR, GAP) {
            match fault.kind {
                Kind::Kill => assert_eq!(fault.lasts, Duration::ZERO),
                Kind::Freeze | Kind::Cut => assert!((1.0..30.0).contains(&fault.lasts.as_secs_f64())),
                Kind::Delay => assert!((10.0..=300.0).contains(&fault.amount)),
                Kind::Loss => assert!((1.0..=10.0).contains(&fault.amount)),
            }
        }
    }
}
