//! Odometry calibration as a sequence of independent measurement jobs (the paper's section
//! 2.5), without any networking or threads: whoever runs the jobs hands the measurements back.
//!
//! 1. First pass, for each of the 42 headings (walk direction and turn-walk ratio, or turning
//!    only): requests of growing speed, uncalibrated; where the measured speed stops growing
//!    is the heading's maximum, a quarter of it its small speed, and the medium speed is the
//!    sampled speed that lets three linear pieces follow the measured curve best.
//! 2. Then, repeatedly: every one of the 126 moving boundary points is measured with the
//!    table so far, the mean difference between requested and measured speed is recorded
//!    (the paper's figure 6b), and each point's correction moves by half its difference.
//!    A last measurement round gives the error after the final adjustment.

use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::measurement::{ArcJob, ArcMeasurement};
use gaitfarm_protocol::walk::WalkRequest;
use gaitfarm_protocol::walk_polar::{BoundaryPoint, Heading, LEVELS, Normalisation, PolarRequest, headings};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationPlan {
    pub normalisation: Normalisation,
    /// The first pass's normalised speeds, growing; empty skips the pass (the table's levels
    /// stay as they are).
    pub first_pass_speeds: Vec<f64>,
    /// A speed counts as still growing while it gains at least this share.
    pub growth: f64,
    /// Second-pass adjustments.
    pub iterations: u32,
    /// Only these headings [default: all 42].
    pub headings: Option<Vec<Heading>>,
}

impl Default for CalibrationPlan {
    fn default() -> Self {
        Self {
            normalisation: Normalisation::default(),
            first_pass_speeds: vec![0.15, 0.3, 0.45, 0.6, 0.8, 1.0, 1.25],
            growth: 0.03,
            iterations: 3,
            headings: None,
        }
    }
}

impl CalibrationPlan {
    /// The plan for continuing from an existing table: its speeds and normalisation stay, so
    /// there is no first pass. With no iterations it only measures how well the table does.
    pub fn continuing(mut self, table: &CalibrationTable) -> Self {
        self.first_pass_speeds.clear();
        self.normalisation = table.normalisation;
        self
    }
}

/// Which job of which phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum MeasureId {
    /// First pass: a heading at its `step`-th speed.
    Sweep { heading: Heading, step: usize },
    /// Second pass: a boundary point in round `round` (0 before any adjustment).
    Point { point: BoundaryPoint, round: u32 },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    FirstPass,
    Round(u32),
    Done,
}

pub struct CalibrationRun {
    plan: CalibrationPlan,
    gait: GaitParams,
    surface: Surface,
    seed: u64,
    table: CalibrationTable,
    phase: Phase,
    pending: Vec<(MeasureId, ArcJob)>,
    /// `None` where the measurement failed (the pattern was not seen at one end).
    results: Vec<(MeasureId, Option<ArcMeasurement>)>,
    /// The mean difference between requested and measured speed (normalised) per round,
    /// and how many points could not be measured in it.
    errors: Vec<f64>,
    unmeasured: Vec<usize>,
}

/// The normalised distance between two requests.
pub fn speed_error(a: &WalkRequest, b: &WalkRequest, n: &Normalisation) -> f64 {
    let f = (a.forward_mm_s - b.forward_mm_s) / n.linear_mm_s;
    let s = (a.left_mm_s - b.left_mm_s) / n.linear_mm_s;
    let t = (a.turn_rad_s - b.turn_rad_s) / n.turn_rad_s;
    (f * f + s * s + t * t).sqrt()
}

impl CalibrationRun {
    /// A calibration starting from `table`: the first pass (unless the plan has none), then
    /// the plan's iterations. The table gives the parameter sets of the boundary points
    /// (specialised ones, or none) and, without a first pass, the speeds.
    pub fn new(plan: CalibrationPlan, table: CalibrationTable, gait: GaitParams, surface: Surface, seed: u64) -> Self {
        let mut run = Self {
            plan,
            gait,
            surface,
            seed,
            table,
            phase: Phase::FirstPass,
            pending: Vec::new(),
            results: Vec::new(),
            errors: Vec::new(),
            unmeasured: Vec::new(),
        };
        if run.plan.first_pass_speeds.is_empty() {
            run.phase = Phase::Round(0);
        }
        run.open_phase();
        run
    }

    fn headings(&self) -> Vec<Heading> {
        self.plan.headings.clone().unwrap_or_else(headings)
    }

    fn job(&self, request: WalkRequest, table: CalibrationTable, salt: u64) -> ArcJob {
        ArcJob {
            gait: self.gait,
            calibration: Some(Box::new(table)),
            request,
            surface: self.surface,
            seed: self.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(salt),
            body: BodyVariant::NOMINAL,
        }
    }

    fn open_phase(&mut self) {
        self.results.clear();
        self.pending = match self.phase {
            Phase::FirstPass => {
                let mut jobs = Vec::new();
                let sweeps = self.table.for_sweeps();
                for heading in self.headings() {
                    let (alpha_rad, delta_rad) = heading.angles();
                    for (step, &r) in self.plan.first_pass_speeds.iter().enumerate() {
                        let request = PolarRequest { alpha_rad, delta_rad, r }.to_request(&self.plan.normalisation);
                        let salt = jobs.len() as u64;
                        jobs.push((MeasureId::Sweep { heading, step }, self.job(request, sweeps.clone(), salt)));
                    }
                }
                jobs
            }
            Phase::Round(round) => {
                let mut jobs = Vec::new();
                for heading in self.headings() {
                    for level in LEVELS {
                        let point = BoundaryPoint::Moving { heading, level };
                        let salt = 1000 + jobs.len() as u64;
                        let request = self.table.request_at(point);
                        jobs.push((MeasureId::Point { point, round }, self.job(request, self.table.clone(), salt)));
                    }
                }
                jobs
            }
            Phase::Done => Vec::new(),
        };
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The current phase's jobs; all of them independent of each other.
    pub fn jobs(&self) -> &[(MeasureId, ArcJob)] {
        &self.pending
    }

    /// How many of the current phase's jobs are not measured yet.
    pub fn remaining(&self) -> usize {
        self.pending.len() - self.results.len()
    }

    /// The current phase's jobs not measured yet.
    pub fn open_jobs(&self) -> Vec<(MeasureId, ArcJob)> {
        let done = |id: &MeasureId| self.results.iter().any(|(r, _)| r == id);
        self.pending.iter().filter(|(id, _)| !done(id)).cloned().collect()
    }

    pub fn table(&self) -> &CalibrationTable {
        &self.table
    }

    /// The mean speed error of every round so far: before calibration, then after each
    /// adjustment.
    pub fn errors(&self) -> &[f64] {
        &self.errors
    }

    /// Per round, the points that could not be measured.
    pub fn unmeasured(&self) -> &[usize] {
        &self.unmeasured
    }

    /// Takes one measurement, or `None` for one that could not be made (it is left out: a
    /// sweep stops growing there, a point keeps its correction); when the phase has all of
    /// its, moves to the next phase.
    pub fn submit(&mut self, id: MeasureId, measurement: Option<ArcMeasurement>) {
        if !self.pending.iter().any(|(p, _)| *p == id) || self.results.iter().any(|(r, _)| *r == id) {
            return;
        }
        self.results.push((id, measurement));
        if self.results.len() < self.pending.len() {
            return;
        }
        self.results.sort_by_key(|(id, _)| *id);
        match self.phase {
            Phase::FirstPass => {
                self.choose_levels();
                self.phase = Phase::Round(0);
            }
            Phase::Round(round) => {
                let n = self.plan.normalisation;
                let measured: Vec<&ArcMeasurement> = self.results.iter().filter_map(|(_, m)| m.as_ref()).collect();
                let total: f64 = measured.iter().map(|m| speed_error(&m.requested, &m.measured, &n)).sum();
                self.errors.push(total / measured.len().max(1) as f64);
                self.unmeasured.push(self.results.len() - measured.len());
                if round == self.plan.iterations {
                    self.phase = Phase::Done;
                } else {
                    for (id, m) in std::mem::take(&mut self.results) {
                        if let (MeasureId::Point { point, .. }, Some(m)) = (id, m) {
                            self.table.adjust(point, &m.requested, &m.measured);
                        }
                    }
                    self.phase = Phase::Round(round + 1);
                }
            }
            Phase::Done => {}
        }
        self.open_phase();
    }

    /// The first pass's conclusion for every heading: small, medium and maximum speed.
    fn choose_levels(&mut self) {
        let n = self.plan.normalisation;
        let all = headings();
        for heading in self.headings() {
            // (requested r, measured speed along the heading) for each step.
            let (alpha_rad, delta_rad) = heading.angles();
            let unit = PolarRequest { alpha_rad, delta_rad, r: 1.0 }.to_request(&n);
            let curve: Vec<(f64, f64)> = self
                .results
                .iter()
                .filter_map(|(id, m)| match (id, m) {
                    (MeasureId::Sweep { heading: h, step }, Some(m)) if *h == heading => {
                        Some((self.plan.first_pass_speeds[*step], speed_along(&m.measured, &unit)))
                    }
                    _ => None,
                })
                .collect();
            let mut top = 0;
            for i in 1..curve.len() {
                let consecutive = self.plan.first_pass_speeds.get(i) == Some(&curve[i].0);
                if consecutive && curve[i].1 >= curve[top].1 * (1.0 + self.plan.growth) {
                    top = i;
                } else {
                    break;
                }
            }
            let max = curve.get(top).map_or(0.3, |c| c.1).max(0.05);
            let small = 0.25 * max;
            // The medium that lets the pieces 0-small-medium-max follow the measured curve best.
            let inside: Vec<f64> = curve[..=top.min(curve.len().saturating_sub(1))]
                .iter()
                .map(|c| c.1)
                .filter(|&m| m > small * 1.05 && m < max * 0.95)
                .collect();
            let medium = inside
                .iter()
                .copied()
                .min_by(|a, b| deviation(&curve, small, *a, max).total_cmp(&deviation(&curve, small, *b, max)))
                .unwrap_or(0.6 * max);
            if let Some(h) = all.iter().position(|x| *x == heading) {
                for (boundary, r) in self.table.headings[h].iter_mut().zip([small, medium, max]) {
                    boundary.r = r;
                    boundary.correction = [0.0; 3];
                }
            }
        }
    }
}

/// How far along a heading (`unit`: its request at r = 1) a measured motion got: the least of
/// its components' shares, so that a walk that turned only half as fast as the heading asks
/// counts as half the speed however fast it walked. Every boundary level then is a motion the
/// robot was seen to make, which the corrections can reach (a level beyond it leaves a
/// residual that no round removes).
fn speed_along(measured: &WalkRequest, unit: &WalkRequest) -> f64 {
    let components = [
        (measured.forward_mm_s, unit.forward_mm_s),
        (measured.left_mm_s, unit.left_mm_s),
        (measured.turn_rad_s, unit.turn_rad_s),
    ];
    // Components the heading hardly has (a thousandth of its largest) say nothing of its speed.
    let largest = components.iter().map(|(_, u)| u.abs()).fold(0.0, f64::max);
    components
        .iter()
        .filter(|(_, u)| u.abs() > 1e-3 * largest)
        .map(|(m, u)| m / u)
        .fold(f64::INFINITY, f64::min)
        .clamp(0.0, f64::MAX)
}

/// Linear interpolation through points sorted by x, held at the ends.
fn interpolate(points: &[(f64, f64)], x: f64) -> f64 {
    let i = points.partition_point(|p| p.0 <= x).clamp(1, points.len() - 1);
    let (a, b) = (points[i - 1], points[i]);
    a.1 + (x - a.0) / (b.0 - a.0).max(1e-12) * (b.1 - a.1)
}

/// How far the three linear pieces through 0, small, medium and max stray from the sweep: the
/// sweep says which request gives which speed; the pieces approximate that inverse.
fn deviation(curve: &[(f64, f64)], small: f64, medium: f64, max: f64) -> f64 {
    let mut inverse: Vec<(f64, f64)> = vec![(0.0, 0.0)];
    inverse.extend(curve.iter().filter(|(_, m)| *m <= max * 1.0001).map(|(r, m)| (*m, *r)));
    inverse.sort_by(|a, b| a.0.total_cmp(&b.0));
    if inverse.len() < 2 {
        return 0.0;
    }
    let knots: Vec<(f64, f64)> = [0.0, small, medium, max].iter().map(|&m| (m, interpolate(&inverse, m))).collect();
    inverse.iter().map(|(m, r)| (r - interpolate(&knots, *m)).abs()).fold(0.0, f64::max)
}
