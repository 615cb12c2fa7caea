//! CMA-ES (Hansen's covariance matrix adaptation evolution strategy, with the default
//! weights and learning rates of Hansen's tutorial, 2016) in the genes' unit cube. Each
//! generation draws `population` samples from N(mean, sigma^2 C); the better half, weighted by
//! rank, moves the mean and adapts C and sigma. A sample outside the cube is clamped into it,
//! and the clamped point, which is what was evaluated, is what the update learns from.
//!
//! Written here rather than taken from the `cmaes` crate: that crate owns the loop (it calls
//! the objective itself), so it cannot lease a generation to workers and hear back later, and
//! its state cannot be stored to resume a killed run bit for bit.

use super::unit_cube::{self, DIMENSION, Point};
use crate::evolution::generation::{GenerationError, Individual, Origin, Population};
use gaitfarm_protocol::GaitParams;
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CmaesSettings {
    /// Samples per generation (lambda): 4 + 3 ln 17, rounded down, is Hansen's default.
    pub population: usize,
    /// The first step size, as a share of each gene's range.
    pub sigma: f64,
}

impl Default for CmaesSettings {
    fn default() -> Self {
        Self { population: 12, sigma: 0.03 }
    }
}

/// The search distribution and its evolution paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cmaes {
    settings: CmaesSettings,
    mean: Point,
    sigma: f64,
    /// C, row by row.
    covariance: Vec<Point>,
    path_sigma: Point,
    path_c: Point,
    /// Updates made so far.
    updates: u32,
}

/// The strategy's constants for `lambda` samples in `DIMENSION` dimensions.
struct Constants {
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    /// E||N(0, I)||.
    chi_n: f64,
}

impl Constants {
    fn new(lambda: usize) -> Self {
        let n = DIMENSION as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu).map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln()).collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (n + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (n + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / n) / (n + 4.0 + 2.0 * mu_eff / n);
        let c_1 = 2.0 / ((n + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((n + 2.0).powi(2) + mu_eff));
        let chi_n = n.sqrt() * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n));
        Self { weights, mu_eff, c_sigma, d_sigma, c_c, c_1, c_mu, chi_n }
    }
}

impl Cmaes {
    /// The distribution around `known` and the first population: the known set, then the
    /// first generation's samples.
    pub fn start(settings: CmaesSettings, known: GaitParams, rng: &mut impl Rng) -> (Self, Population) {
        let identity = (0..DIMENSION).map(|i| (0..DIMENSION).map(|j| f64::from(u8::from(i == j))).collect()).collect();
        let cmaes = Self {
            settings,
            mean: unit_cube::to_unit(&known),
            sigma: settings.sigma,
            covariance: identity,
            path_sigma: vec![0.0; DIMENSION],
            path_c: vec![0.0; DIMENSION],
            updates: 0,
        };
        let mut made = vec![(known, Origin::Known)];
        made.extend(cmaes.samples(rng));
        (cmaes, Population::first(made))
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    fn covariance(&self) -> DMatrix<f64> {
        let c = DMatrix::from_fn(DIMENSION, DIMENSION, |i, j| self.covariance[i][j]);
        // Kept symmetric against rounding.
        (&c + c.transpose()) * 0.5
    }

    /// C's eigenvectors (columns) and the square roots of its eigenvalues.
    fn decomposition(&self) -> (DMatrix<f64>, DVector<f64>) {
        let eigen = SymmetricEigen::new(self.covariance());
        let roots = eigen.eigenvalues.map(|v| v.max(1e-20).sqrt());
        (eigen.eigenvectors, roots)
    }

    /// One generation's samples, clamped into the cube.
    fn samples(&self, rng: &mut impl Rng) -> Vec<(GaitParams, Origin)> {
        let (b, d) = self.decomposition();
        let mean = DVector::from_column_slice(&self.mean);
        (0..self.settings.population)
            .map(|_| {
                let z = DVector::from_vec(unit_cube::standard_normal(rng));
                let x = &mean + &b * d.component_mul(&z) * self.sigma;
                let mut point: Point = x.iter().copied().collect();
                unit_cube::clamp(&mut point);
                (unit_cube::from_unit(&point), Origin::Sample)
            })
            .collect()
    }

    /// Told the generation (its first individual is the best so far, kept; the rest are the
    /// samples): moves the distribution and asks the next generation.
    pub fn next(&mut self, evaluated: &Population, rng: &mut impl Rng) -> Result<Population, GenerationError> {
        let ranked = evaluated.ranked()?;
        let incumbent = ranked[0].clone();
        // Ranked best first; the kept individual is not one of this generation's samples.
        let kept = evaluated.individuals[0].id;
        let samples: Vec<&Individual> = ranked.into_iter().filter(|i| i.id != kept).collect();
        self.update(&samples);
        let made = self.samples(rng);
        Ok(evaluated.successor(vec![incumbent], made))
    }

    /// The update from `ranked` samples, best first.
    fn update(&mut self, ranked: &[&Individual]) {
        let k = Constants::new(self.settings.population);
        let n = DIMENSION;
        let mean = DVector::from_column_slice(&self.mean);
        let steps: Vec<DVector<f64>> = ranked
            .iter()
            .take(k.weights.len())
            .map(|i| (DVector::from_vec(unit_cube::to_unit(&i.gait)) - &mean) / self.sigma)
            .collect();
        let mut y_w = DVector::zeros(n);
        for (w, y) in k.weights.iter().zip(&steps) {
            y_w += y * *w;
        }
        let (b, d) = self.decomposition();
        let inverse_root = &b * DMatrix::from_diagonal(&d.map(|v| 1.0 / v)) * b.transpose();
        let p_sigma = DVector::from_column_slice(&self.path_sigma) * (1.0 - k.c_sigma)
            + &inverse_root * &y_w * (k.c_sigma * (2.0 - k.c_sigma) * k.mu_eff).sqrt();
        let generations = f64::from(self.updates + 1);
        let h_sigma = p_sigma.norm() / (1.0 - (1.0 - k.c_sigma).powf(2.0 * generations)).sqrt()
            < (1.4 + 2.0 / (n as f64 + 1.0)) * k.chi_n;
        let h = f64::from(u8::from(h_sigma));
        let p_c = DVector::from_column_slice(&self.path_c) * (1.0 - k.c_c)
            + &y_w * (h * (k.c_c * (2.0 - k.c_c) * k.mu_eff).sqrt());
        let mut c = self.covariance() * (1.0 - k.c_1 - k.c_mu + (1.0 - h) * k.c_1 * k.c_c * (2.0 - k.c_c))
            + &p_c * p_c.transpose() * k.c_1;
        for (w, y) in k.weights.iter().zip(&steps) {
            c += y * y.transpose() * (k.c_mu * w);
        }
        let mut new_mean: Point = (&mean + &y_w * self.sigma).iter().copied().collect();
        unit_cube::clamp(&mut new_mean);
        self.mean = new_mean;
        self.sigma *= ((k.c_sigma / k.d_sigma) * (p_sigma.norm() / k.chi_n - 1.0)).exp();
        // Beyond the cube's size a step means nothing; below it the search has stalled.
        self.sigma = self.sigma.clamp(1e-6, 1.0);
        self.covariance = (0..n).map(|i| (0..n).map(|j| c[(i, j)]).collect()).collect();
        self.path_sigma = p_sigma.iter().copied().collect();
        self.path_c = p_c.iter().copied().collect();
        self.updates += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Fitness: higher nearer the cube's centre.
    fn tell(population: &mut Population) {
        for individual in &mut population.individuals {
            if individual.fitness.is_none() {
                let distance: f64 = unit_cube::to_unit(&individual.gait).iter().map(|x| (x - 0.5).powi(2)).sum();
                individual.add_fitness(-distance);
            }
        }
    }

    #[test]
    fn it_finds_the_centre_of_a_sphere_and_its_step_shrinks_there() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let known = gaitfarm_protocol::known_gait::known_gait();
        let settings = CmaesSettings { sigma: 0.1, ..CmaesSettings::default() };
        let (mut cmaes, mut population) = Cmaes::start(settings, known, &mut rng);
        assert_eq!(population.individuals.len(), 13);
        tell(&mut population);
        let start = population.ranked().unwrap()[0].fitness.unwrap();
        for _ in 0..120 {
            population = cmaes.next(&population, &mut rng).unwrap();
            assert_eq!(population.individuals.len(), 13, "the best so far and twelve samples");
            tell(&mut population);
        }
        let best = population.ranked().unwrap()[0].fitness.unwrap();
        assert!(best > -1e-4 && best > start * 0.001, "best {best}, start {start}");
        assert!(cmaes.sigma() < 0.02, "sigma {}", cmaes.sigma());
    }
}
