//! The genetic operators on parameter sets (genes in the order of `gait_params::GENE_NAMES`).
//!
//! - Mutation changes each gene with probability `gene_rate` (the paper: 30 %), uniformly by up
//!   to +-`range` (6 %) of its value.
//! - Recombination sets each gene at random between the two parents' values, or beyond the
//!   better parent in its direction: gene = worse + t (better - worse), t uniform in
//!   [0, 1 + `extrapolation`].
//!
//! Every offspring is clamped to the parameter bounds, so it is always a valid set.

use gaitfarm_protocol::GaitParams;
use rand::Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OperatorSettings {
    /// Probability that mutation changes a gene.
    pub gene_rate: f64,
    /// Largest relative change of a mutated gene.
    pub range: f64,
    /// How far past the better parent recombination may go, as a share of the parents' gap.
    pub extrapolation: f64,
}

impl Default for OperatorSettings {
    fn default() -> Self {
        Self { gene_rate: 0.3, range: 0.06, extrapolation: 0.25 }
    }
}

/// A mutation of `parent`.
pub fn mutate(parent: &GaitParams, settings: &OperatorSettings, rng: &mut impl Rng) -> GaitParams {
    let mut genes = parent.genes();
    for gene in &mut genes {
        if rng.random_bool(settings.gene_rate) {
            *gene *= 1.0 + rng.random_range(-settings.range..=settings.range);
        }
    }
    GaitParams::from_genes_clamped(genes)
}

/// A recombination of two parents, `better` having the higher fitness.
pub fn recombine(
    better: &GaitParams,
    worse: &GaitParams,
    settings: &OperatorSettings,
    rng: &mut impl Rng,
) -> GaitParams {
    let (b, w) = (better.genes(), worse.genes());
    let genes = std::array::from_fn(|i| {
        let t = rng.random_range(0.0..=1.0 + settings.extrapolation);
        w[i] + t * (b[i] - w[i])
    });
    GaitParams::from_genes_clamped(genes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gaitfarm_protocol::gait_params::GENE_BOUNDS;
    use rand::SeedableRng;

    fn parent() -> GaitParams {
        GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.4 * lo + 0.6 * hi)).unwrap()
    }

    #[test]
    fn mutation_changes_three_genes_in_ten_by_at_most_six_percent() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let settings = OperatorSettings::default();
        let p = parent().genes();
        let (mut changed, mut total) = (0u64, 0u64);
        for _ in 0..20_000 {
            let child = mutate(&parent(), &settings, &mut rng).genes();
            for (c, g) in child.iter().zip(p) {
                total += 1;
                if c != &g {
                    changed += 1;
                    assert!((c - g).abs() <= 0.06 * g.abs() + 1e-12, "{g} -> {c}");
                }
            }
        }
        let rate = changed as f64 / total as f64;
        assert!((rate - 0.3).abs() < 0.005, "mutation rate {rate}");
    }

    #[test]
    fn recombination_stays_between_the_parents_or_beyond_the_better() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let settings = OperatorSettings::default();
        let worse = GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.45 * lo + 0.55 * hi)).unwrap();
        let better = GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, hi)| 0.55 * lo + 0.45 * hi)).unwrap();
        let (b, w) = (better.genes(), worse.genes());
        let (mut between, mut beyond) = (0u64, 0u64);
        for _ in 0..20_000 {
            let child = recombine(&better, &worse, &settings, &mut rng).genes();
            for i in 0..17 {
                let t = (child[i] - w[i]) / (b[i] - w[i]);
                assert!((-1e-9..=1.25 + 1e-9).contains(&t), "gene {i}: t = {t}");
                if t <= 1.0 { between += 1 } else { beyond += 1 }
            }
        }
        // t is uniform on [0, 1.25]: a fifth of the genes land beyond the better parent.
        let share = beyond as f64 / (between + beyond) as f64;
        assert!((share - 0.2).abs() < 0.01, "beyond share {share}");
    }

    #[test]
    fn offspring_are_clamped_to_the_bounds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let settings = OperatorSettings { gene_rate: 1.0, range: 0.5, extrapolation: 3.0 };
        let at_top = GaitParams::from_genes(&GENE_BOUNDS.map(|(_, hi)| hi)).unwrap();
        let at_bottom = GaitParams::from_genes(&GENE_BOUNDS.map(|(lo, _)| lo)).unwrap();
        for _ in 0..1000 {
            assert!(mutate(&at_top, &settings, &mut rng).validate().is_ok());
            assert!(recombine(&at_top, &at_bottom, &settings, &mut rng).validate().is_ok());
        }
    }
}
