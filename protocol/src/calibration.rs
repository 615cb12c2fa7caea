//! The odometry calibration table (the paper's sections 2.5 and 2.6): for each of the 127
//! boundary points of `walk_polar`, the speed it stands for, the gains that turn a request at
//! that point into the step sizes that really walk it, and optionally a parameter set of its
//! own. A request between points is interpolated: linearly in the walk direction and the
//! declination between the neighbouring headings, and linearly in speed within each of the
//! ranges [0, small], [small, medium] and [medium, max].
//!
//! A boundary's correction is what must be added to the request (normalised forward, sideways
//! and turning components) for the robot to walk it: a robot that falls short is asked for
//! more, one that drifts left while walking forward is asked to step a little right. At
//! standing the correction is 0; within a range it is interpolated, so that the step sizes
//! asked for are linear in the requested speed.

use crate::gait_params::{GENE_BOUNDS, GENE_NAMES, GaitParams};
use crate::walk::WalkRequest;
use crate::walk_polar::{self, BoundaryPoint, DECLINATIONS, Heading, LEVELS, Normalisation, PolarRequest};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

/// One boundary of one heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Boundary {
    /// The normalised overall speed this boundary stands for.
    pub r: f64,
    /// Added to the normalised forward, sideways and turning components of a request here.
    pub correction: [f64; 3],
    /// A parameter set of its own [default: the table's base set].
    pub gait: Option<GaitParams>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationTable {
    pub normalisation: Normalisation,
    /// Per heading, in `walk_polar::headings()` order (40 walking, then turning left and
    /// right), the small, medium and max boundaries.
    pub headings: Vec<[Boundary; 3]>,
    /// The parameter set of the standing point [default: the base set].
    pub stand_gait: Option<GaitParams>,
    /// Neighbouring parameter sets may differ in any gene by at most this share of the gene's
    /// range, so that interpolating between them stays sound.
    pub max_gene_step: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error("the table has {0} headings; it needs 42 (40 walking, 2 turning)")]
    Headings(usize),
    #[error("{point:?}: {what}")]
    Invalid { point: BoundaryPoint, what: String },
    #[error(
        "the parameter sets of {a:?} and {b:?} differ by {difference:.2} of the range of {gene} (at most {bound:.2}): interpolating between them is not sound"
    )]
    TooDifferent { a: BoundaryPoint, b: BoundaryPoint, gene: &'static str, difference: f64, bound: f64 },
}

/// What the table makes of a request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibrated {
    /// What to ask the uncalibrated engine for.
    pub command: WalkRequest,
    /// The request as it will be walked: the request itself, or its direction at the
    /// fastest calibrated speed when it asked for more. The engine's odometry believes this.
    pub expected: WalkRequest,
}

/// A heading's weight in the interpolation of one request.
type Weighted = Vec<(usize, f64)>;

/// The largest correction of a component, in normalised units.
const MAX_CORRECTION: f64 = 2.0;
/// The share of a measured shortfall a round adds to the correction: repeated rounds converge
/// without flipping the error's sign as long as the robot gains less than 1 / 0.75 of what is
/// added to its command (it gains less than all of it where it falls short). With a half, three
/// rounds left an eighth of the first error; with three quarters, a sixty-fourth, so three
/// rounds reach the measurement's own noise (`gaitfarm calibrate`, docs/benchmarks.md).
const ADJUST_GAIN: f64 = 0.75;

fn heading_index(direction: usize, declination: usize) -> usize {
    (direction % 8) * 5 + declination
}
const TURN_LEFT: usize = 40;
const TURN_RIGHT: usize = 41;

impl CalibrationTable {
    /// A table that changes nothing: no corrections, the speeds at a quarter, 60 % and all
    /// of the normalising speed, no parameter sets of its own.
    pub fn uncalibrated(normalisation: Normalisation) -> Self {
        let level = |r| Boundary { r, correction: [0.0; 3], gait: None };
        Self {
            normalisation,
            headings: vec![[level(0.25), level(0.6), level(1.0)]; 42],
            stand_gait: None,
            max_gene_step: 0.25,
        }
    }

    /// Installs specialised parameter sets: `turning` at every turning-only point, `backward`
    /// at every point that walks straight backward. `validate` then says whether they are
    /// close enough to their neighbours.
    pub fn with_specialised(mut self, turning: Option<GaitParams>, backward: Option<GaitParams>) -> Self {
        for (h, gait) in [(TURN_LEFT, turning), (TURN_RIGHT, turning), (heading_index(4, 2), backward)] {
            if let Some(gait) = gait {
                for boundary in &mut self.headings[h] {
                    boundary.gait = Some(gait);
                }
            }
        }
        self
    }

    /// The table with every correction cleared and the fastest speeds raised to 2, as the
    /// first pass measures with it: requests go through unchanged (bar the parameter sets).
    pub fn for_sweeps(&self) -> Self {
        let mut table = self.clone();
        for levels in &mut table.headings {
            for boundary in levels.iter_mut() {
                boundary.correction = [0.0; 3];
            }
            levels[2].r = 2.0;
        }
        table
    }

    fn point(heading: usize, level: usize) -> BoundaryPoint {
        let heading = match heading {
            TURN_LEFT => Heading::Turn { left: true },
            TURN_RIGHT => Heading::Turn { left: false },
            h => Heading::Walk { direction: (h / 5) as u8, declination: (h % 5) as u8 },
        };
        BoundaryPoint::Moving { heading, level: LEVELS[level] }
    }

    pub fn validate(&self, base: &GaitParams) -> Result<(), CalibrationError> {
        if self.headings.len() != 42 {
            return Err(CalibrationError::Headings(self.headings.len()));
        }
        let n = &self.normalisation;
        if !(n.linear_mm_s.is_finite() && n.linear_mm_s > 0.0 && n.turn_rad_s.is_finite() && n.turn_rad_s > 0.0) {
            let what = format!("the normalisation {n:?} must be positive");
            return Err(CalibrationError::Invalid { point: BoundaryPoint::Stand, what });
        }
        if !(self.max_gene_step.is_finite() && self.max_gene_step > 0.0) {
            let what = format!("max_gene_step = {} must be positive", self.max_gene_step);
            return Err(CalibrationError::Invalid { point: BoundaryPoint::Stand, what });
        }
        let invalid = |point, what: String| CalibrationError::Invalid { point, what };
        if let Some(gait) = &self.stand_gait {
            gait.validate().map_err(|e| invalid(BoundaryPoint::Stand, e.to_string()))?;
        }
        for (h, levels) in self.headings.iter().enumerate() {
            let mut previous = 0.0;
            for (k, b) in levels.iter().enumerate() {
                let point = Self::point(h, k);
                if !(b.r.is_finite() && b.r > previous && b.r <= 2.0) {
                    return Err(invalid(point, format!("speed {} must be above {previous} and at most 2", b.r)));
                }
                previous = b.r;
                if !b.correction.iter().all(|c| c.is_finite() && c.abs() <= MAX_CORRECTION) {
                    let what = format!("corrections {:?} must be within +-{MAX_CORRECTION}", b.correction);
                    return Err(invalid(point, what));
                }
                if let Some(gait) = &b.gait {
                    gait.validate().map_err(|e| invalid(point, e.to_string()))?;
                }
            }
        }
        self.check_neighbours(base)
    }

    fn gait_at(&self, heading: usize, level: usize, base: &GaitParams) -> GaitParams {
        self.headings[heading][level].gait.unwrap_or(*base)
    }

    /// Every pair of neighbouring points: levels of a heading, headings next to each other in
    /// direction or declination, the turning headings and the outer declinations, and standing
    /// and every small boundary.
    fn neighbours() -> Vec<((usize, usize), (usize, usize))> {
        let mut pairs = Vec::new();
        for level in 0..3 {
            for d in 0..8 {
                for j in 0..5 {
                    let h = heading_index(d, j);
                    pairs.push(((h, level), (heading_index(d + 1, j), level)));
                    if j < 4 {
                        pairs.push(((h, level), (heading_index(d, j + 1), level)));
                    }
                }
                pairs.push(((heading_index(d, 4), level), (TURN_LEFT, level)));
                pairs.push(((heading_index(d, 0), level), (TURN_RIGHT, level)));
            }
        }
        for h in 0..42 {
            pairs.push(((h, 0), (h, 1)));
            pairs.push(((h, 1), (h, 2)));
        }
        pairs
    }

    fn check_neighbours(&self, base: &GaitParams) -> Result<(), CalibrationError> {
        let differ = |a: &GaitParams, b: &GaitParams| {
            a.genes().iter().zip(b.genes()).zip(GENE_BOUNDS).zip(GENE_NAMES).find_map(|(((x, y), (lo, hi)), name)| {
                let difference = (x - y).abs() / (hi - lo);
                (difference > self.max_gene_step).then_some((name, difference))
            })
        };
        let too_different = |a, b, (gene, difference)| CalibrationError::TooDifferent {
            a,
            b,
            gene,
            difference,
            bound: self.max_gene_step,
        };
        let stand = self.stand_gait.unwrap_or(*base);
        for h in 0..42 {
            if let Some(found) = differ(&stand, &self.gait_at(h, 0, base)) {
                return Err(too_different(BoundaryPoint::Stand, Self::point(h, 0), found));
            }
        }
        for ((ha, ka), (hb, kb)) in Self::neighbours() {
            if let Some(found) = differ(&self.gait_at(ha, ka, base), &self.gait_at(hb, kb, base)) {
                return Err(too_different(Self::point(ha, ka), Self::point(hb, kb), found));
            }
        }
        Ok(())
    }

    /// The headings around (alpha, delta) and their weights, summing to 1.
    fn weights(alpha: f64, delta: f64) -> Weighted {
        // Between which two of the eight directions, and how far from the first.
        let turns = (alpha.rem_euclid(2.0 * std::f64::consts::PI)) / FRAC_PI_4;
        let d0 = (turns.floor() as usize) % 8;
        let a = turns - turns.floor();
        // DIRECTIONS runs 0, 45, ..., 180, -135, ..., -45: index k is k * 45 degrees.
        let directions = [(d0, 1.0 - a), ((d0 + 1) % 8, a)];
        let delta = delta.clamp(-FRAC_PI_2, FRAC_PI_2);
        let (top, bottom) = (DECLINATIONS[4], DECLINATIONS[0]);
        let mut weights = Vec::new();
        let mut walk_rows = |j0: usize, j1: usize, b: f64, share: f64| {
            for (d, wd) in directions {
                weights.push((heading_index(d, j0), share * wd * (1.0 - b)));
                weights.push((heading_index(d, j1), share * wd * b));
            }
        };
        if delta >= top {
            let b = (delta - top) / (FRAC_PI_2 - top);
            walk_rows(4, 4, 0.0, 1.0 - b);
            weights.push((TURN_LEFT, b));
        } else if delta <= bottom {
            let b = (bottom - delta) / (bottom + FRAC_PI_2);
            walk_rows(0, 0, 0.0, 1.0 - b);
            weights.push((TURN_RIGHT, b));
        } else {
            let j0 = DECLINATIONS.iter().rposition(|&d| d <= delta).unwrap_or(0).min(3);
            let b = (delta - DECLINATIONS[j0]) / (DECLINATIONS[j0 + 1] - DECLINATIONS[j0]);
            walk_rows(j0, j0 + 1, b, 1.0);
        }
        weights.retain(|(_, w)| *w > 0.0);
        weights
    }

    /// Which range a speed falls in, given the blended boundaries: (lower level or None for
    /// standing, upper level, position in the range from 0 to 1), and the speed clamped to max.
    fn range(levels: &[f64; 3], r: f64) -> (Option<usize>, usize, f64, f64) {
        let r = r.min(levels[2]);
        if r <= levels[0] {
            return (None, 0, r / levels[0], r);
        }
        let k = if r <= levels[1] { 0 } else { 1 };
        (Some(k), k + 1, (r - levels[k]) / (levels[k + 1] - levels[k]), r)
    }

    /// The blended speeds and corrections of the three levels around a request.
    fn blend(&self, weights: &Weighted) -> ([f64; 3], [[f64; 3]; 3]) {
        let mut levels = [0.0; 3];
        let mut corrections = [[0.0; 3]; 3];
        for &(h, w) in weights {
            for k in 0..3 {
                let b = &self.headings[h][k];
                levels[k] += w * b.r;
                for (sum, c) in corrections[k].iter_mut().zip(b.correction) {
                    *sum += w * c;
                }
            }
        }
        (levels, corrections)
    }

    /// What to ask the engine for, so that it walks `request`.
    pub fn apply(&self, request: &WalkRequest) -> Calibrated {
        let n = &self.normalisation;
        let polar = PolarRequest::from_request(request, n);
        if polar.r == 0.0 {
            return Calibrated { command: WalkRequest::STAND, expected: WalkRequest::STAND };
        }
        let weights = Self::weights(polar.alpha_rad, polar.delta_rad);
        let (levels, corrections) = self.blend(&weights);
        let (lower, upper, s, r) = Self::range(&levels, polar.r);
        let unit = PolarRequest { r: 1.0, ..polar }.to_request(&Normalisation { linear_mm_s: 1.0, turn_rad_s: 1.0 });
        let expected = [unit.forward_mm_s * r, unit.left_mm_s * r, unit.turn_rad_s * r];
        // The correction goes linearly from the lower boundary's (0 when standing) to the upper's.
        let low = lower.map_or([0.0; 3], |k| corrections[k]);
        let high = corrections[upper];
        let command: [f64; 3] = std::array::from_fn(|c| expected[c] + low[c] + s * (high[c] - low[c]));
        let scale = |v: [f64; 3]| WalkRequest {
            forward_mm_s: v[0] * n.linear_mm_s,
            left_mm_s: v[1] * n.linear_mm_s,
            turn_rad_s: v[2] * n.turn_rad_s,
        };
        Calibrated { command: scale(command), expected: scale(expected) }
    }

    /// Adjusts one boundary toward walking its own speed (the paper's second pass): its
    /// correction moves by [`ADJUST_GAIN`] of the difference between the requested and the
    /// measured motion.
    pub fn adjust(&mut self, point: BoundaryPoint, requested: &WalkRequest, measured: &WalkRequest) {
        let BoundaryPoint::Moving { heading, level } = point else { return };
        let Some(h) = walk_polar::headings().iter().position(|x| *x == heading) else { return };
        let k = LEVELS.iter().position(|l| *l == level).unwrap_or(0);
        let n = &self.normalisation;
        let difference = [
            (requested.forward_mm_s - measured.forward_mm_s) / n.linear_mm_s,
            (requested.left_mm_s - measured.left_mm_s) / n.linear_mm_s,
            (requested.turn_rad_s - measured.turn_rad_s) / n.turn_rad_s,
        ];
        let boundary = &mut self.headings[h][k];
        for (c, d) in boundary.correction.iter_mut().zip(difference) {
            *c = (*c + ADJUST_GAIN * d).clamp(-MAX_CORRECTION, MAX_CORRECTION);
        }
    }

    /// The request that stands exactly at a boundary point.
    pub fn request_at(&self, point: BoundaryPoint) -> WalkRequest {
        let BoundaryPoint::Moving { heading, level } = point else { return WalkRequest::STAND };
        let h = walk_polar::headings().iter().position(|x| *x == heading).unwrap_or(0);
        let k = LEVELS.iter().position(|l| *l == level).unwrap_or(0);
        let (alpha_rad, delta_rad) = heading.angles();
        PolarRequest { alpha_rad, delta_rad, r: self.headings[h][k].r }.to_request(&self.normalisation)
    }

    /// The parameter set for `request`: the boundaries' sets (or `base`) interpolated gene by
    /// gene with the same weights as the speeds.
    pub fn gait_for(&self, request: &WalkRequest, base: &GaitParams) -> GaitParams {
        let polar = PolarRequest::from_request(request, &self.normalisation);
        let stand = self.stand_gait.unwrap_or(*base);
        if polar.r == 0.0 {
            return stand;
        }
        let weights = Self::weights(polar.alpha_rad, polar.delta_rad);
        let (levels, _) = self.blend(&weights);
        let (lower, upper, s, _) = Self::range(&levels, polar.r);
        let mut genes = [0.0; 17];
        for &(h, w) in &weights {
            let high = self.gait_at(h, upper, base).genes();
            let low = lower.map_or(stand, |k| self.gait_at(h, k, base)).genes();
            for (gene, (l, hi)) in genes.iter_mut().zip(low.iter().zip(high)) {
                *gene += w * (l + s * (hi - l));
            }
        }
        GaitParams::from_genes_clamped(genes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walk_polar::{DIRECTIONS, Level, boundary_points};
    use proptest::prelude::*;

    fn base() -> GaitParams {
        GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.5 * (lo + hi))).unwrap()
    }

    fn distance(a: &WalkRequest, b: &WalkRequest) -> f64 {
        (a.forward_mm_s - b.forward_mm_s).abs()
            + (a.left_mm_s - b.left_mm_s).abs()
            + 100.0 * (a.turn_rad_s - b.turn_rad_s).abs()
    }

    /// A table with corrections that vary from heading to heading and level to level.
    fn calibrated() -> CalibrationTable {
        let mut table = CalibrationTable::uncalibrated(Normalisation::default());
        for (h, levels) in table.headings.iter_mut().enumerate() {
            for (k, b) in levels.iter_mut().enumerate() {
                b.correction = [0.01 * h as f64, 0.1 - 0.05 * k as f64, -0.2 + 0.02 * (h % 5) as f64];
                b.r += 0.01 * (h % 3) as f64;
            }
        }
        table
    }

    #[test]
    fn the_weights_name_the_neighbouring_headings() {
        for (alpha, delta) in [(0.3, 0.1), (-2.9, 1.2), (3.1, -1.5), (0.0, FRAC_PI_2)] {
            let weights = CalibrationTable::weights(alpha, delta);
            let sum: f64 = weights.iter().map(|(_, w)| w).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{alpha} {delta}: {weights:?}");
        }
        // Exactly at a walking point, and on the spot: one heading.
        assert_eq!(CalibrationTable::weights(DIRECTIONS[3], DECLINATIONS[1]), vec![(heading_index(3, 1), 1.0)]);
        assert_eq!(CalibrationTable::weights(0.0, FRAC_PI_2), vec![(TURN_LEFT, 1.0)]);
        assert_eq!(boundary_points().len(), 1 + 3 * 42);
    }

    #[test]
    fn at_a_boundary_point_the_command_is_its_request_plus_its_correction() {
        let table = calibrated();
        let n = table.normalisation;
        let (h, k) = (heading_index(2, 3), 1);
        let b = table.headings[h][k];
        let request = PolarRequest { alpha_rad: DIRECTIONS[2], delta_rad: DECLINATIONS[3], r: b.r }.to_request(&n);
        let point =
            BoundaryPoint::Moving { heading: Heading::Walk { direction: 2, declination: 3 }, level: Level::Medium };
        assert!(distance(&table.request_at(point), &request) < 1e-9);
        let command = table.apply(&request).command;
        assert!((command.forward_mm_s - request.forward_mm_s - b.correction[0] * n.linear_mm_s).abs() < 1e-9);
        assert!((command.left_mm_s - request.left_mm_s - b.correction[1] * n.linear_mm_s).abs() < 1e-9);
        assert!((command.turn_rad_s - request.turn_rad_s - b.correction[2] * n.turn_rad_s).abs() < 1e-9);
    }

    #[test]
    fn adjusting_moves_the_correction_by_three_quarters_of_the_difference() {
        let mut table = CalibrationTable::uncalibrated(Normalisation::default());
        let point = BoundaryPoint::Moving { heading: Heading::Turn { left: true }, level: Level::Max };
        let requested = table.request_at(point);
        let measured = WalkRequest { forward_mm_s: 40.0, left_mm_s: 0.0, turn_rad_s: requested.turn_rad_s - 0.6 };
        table.adjust(point, &requested, &measured);
        let correction = table.headings[TURN_LEFT][2].correction;
        for (c, want) in correction.iter().zip([-0.075, 0.0, 0.15]) {
            assert!((c - want).abs() < 1e-12, "{correction:?}");
        }
        // The other points are untouched.
        assert_eq!(table.headings[TURN_LEFT][1].correction, [0.0; 3]);
    }

    #[test]
    fn too_different_neighbours_are_refused() {
        let mut table = CalibrationTable::uncalibrated(Normalisation::default());
        table.validate(&base()).unwrap();
        let mut fast_turn = base();
        fast_turn.x_f -= 10.0;
        table.headings[TURN_LEFT][2].gait = Some(fast_turn);
        table.validate(&base()).unwrap();
        let mut far = base();
        far.x_f = GENE_BOUNDS[0].0;
        table.headings[TURN_LEFT][2].gait = Some(far);
        let error = table.validate(&base()).unwrap_err();
        assert!(matches!(error, CalibrationError::TooDifferent { gene: "x_f", .. }), "{error}");
        let mut broken = CalibrationTable::uncalibrated(Normalisation::default());
        broken.headings[5][1].r = 0.1;
        assert!(broken.validate(&base()).is_err(), "speeds must grow with the level");
    }

    proptest! {
        #[test]
        fn an_uncalibrated_table_changes_nothing(f in -390.0..390.0f64, s in -390.0..390.0f64, t in -2.9..2.9f64) {
            let table = CalibrationTable::uncalibrated(Normalisation::default());
            let request = WalkRequest { forward_mm_s: f, left_mm_s: s, turn_rad_s: t };
            prop_assume!(PolarRequest::from_request(&request, &table.normalisation).r <= 1.0);
            let calibrated = table.apply(&request);
            prop_assert!(distance(&calibrated.command, &request) < 1e-6);
            prop_assert!(distance(&calibrated.expected, &request) < 1e-6);
        }

        #[test]
        fn calibration_is_continuous_across_points_and_ranges(
            f in -420.0..420.0f64, s in -420.0..420.0f64, t in -3.2..3.2f64,
            df in -0.5..0.5f64, ds in -0.5..0.5f64, dt in -0.004..0.004f64,
        ) {
            let table = calibrated();
            let a = WalkRequest { forward_mm_s: f, left_mm_s: s, turn_rad_s: t };
            let b = WalkRequest { forward_mm_s: f + df, left_mm_s: s + ds, turn_rad_s: t + dt };
            let step = distance(&a, &b);
            // Lipschitz: a small change of the request is a small change of the command.
            prop_assert!(distance(&table.apply(&a).command, &table.apply(&b).command) <= 12.0 * step + 1e-9);
            let (ga, gb) = (table.gait_for(&a, &base()).genes(), table.gait_for(&b, &base()).genes());
            prop_assert!(ga.iter().zip(gb).all(|(x, y)| (x - y).abs() < 1e-9), "one set everywhere");
        }

        #[test]
        fn parameter_sets_blend_continuously(f in -420.0..420.0f64, s in -420.0..420.0f64, t in -3.2..3.2f64, d in -0.5..0.5f64) {
            let mut table = CalibrationTable::uncalibrated(Normalisation::default());
            let mut turning = base();
            turning.x_f -= 8.0;
            turning.x_h += 8.0;
            table.headings[TURN_LEFT] = table.headings[TURN_LEFT].map(|b| Boundary { gait: Some(turning), ..b });
            table.validate(&base()).unwrap();
            let a = WalkRequest { forward_mm_s: f, left_mm_s: s, turn_rad_s: t };
            let b = WalkRequest { forward_mm_s: f + d, left_mm_s: s - d, turn_rad_s: t + d / 100.0 };
            let (ga, gb) = (table.gait_for(&a, &base()), table.gait_for(&b, &base()));
            prop_assert!((ga.x_f - gb.x_f).abs() <= 8.0 * 0.05 + 1e-9);
        }
    }

    #[test]
    fn specialised_sets_go_to_their_points() {
        let mut turning = base();
        turning.x_f -= 8.0;
        let mut backward = base();
        backward.step_frames += 2.0;
        let table =
            CalibrationTable::uncalibrated(Normalisation::default()).with_specialised(Some(turning), Some(backward));
        table.validate(&base()).unwrap();
        let back = WalkRequest { forward_mm_s: -300.0, left_mm_s: 0.0, turn_rad_s: 0.0 };
        assert_eq!(table.gait_for(&back, &base()), backward);
        let spin = WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: -2.0 };
        assert_eq!(table.gait_for(&spin, &base()), turning);
        // The sweeps' table passes requests through, beyond the usual fastest speed too.
        let fast = WalkRequest { forward_mm_s: 600.0, left_mm_s: 0.0, turn_rad_s: 0.0 };
        assert_eq!(table.for_sweeps().apply(&fast).command, fast);
    }

    #[test]
    fn turning_on_the_spot_takes_the_turning_set() {
        let mut table = CalibrationTable::uncalibrated(Normalisation::default());
        let mut turning = base();
        turning.x_f -= 8.0;
        table.headings[TURN_LEFT] = table.headings[TURN_LEFT].map(|b| Boundary { gait: Some(turning), ..b });
        let spin = WalkRequest { forward_mm_s: 0.0, left_mm_s: 0.0, turn_rad_s: 2.5 };
        assert_eq!(table.gait_for(&spin, &base()), turning);
        let straight = WalkRequest { forward_mm_s: 300.0, left_mm_s: 0.0, turn_rad_s: 0.0 };
        assert_eq!(table.gait_for(&straight, &base()), base());
    }
}
