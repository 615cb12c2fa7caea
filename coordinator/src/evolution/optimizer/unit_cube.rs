//! The genes' bounds as the unit cube: every optimizer but the GA searches there, so that one
//! step size means the same share of every gene's range, and clamps what it asks into it.

use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::gait_params::GENE_BOUNDS;
use rand::Rng;
use rand_distr::StandardNormal;

/// The number of genes.
pub const DIMENSION: usize = GENE_BOUNDS.len();

/// A point of the unit cube, one coordinate per gene in the order of `GENE_NAMES`.
pub type Point = Vec<f64>;

/// Where `gait` lies in the cube: 0 at each gene's lower bound, 1 at its upper.
pub fn to_unit(gait: &GaitParams) -> Point {
    gait.genes().iter().zip(GENE_BOUNDS).map(|(g, (lo, hi))| (g - lo) / (hi - lo)).collect()
}

/// Moves `point` into the cube (NaN to 0).
pub fn clamp(point: &mut [f64]) {
    for x in point {
        *x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    }
}

/// The parameter set at `point`, clamped into the bounds.
pub fn from_unit(point: &[f64]) -> GaitParams {
    let genes = std::array::from_fn(|i| {
        let (lo, hi) = GENE_BOUNDS[i];
        lo + point.get(i).copied().unwrap_or(0.0) * (hi - lo)
    });
    GaitParams::from_genes_clamped(genes)
}

/// `DIMENSION` independent standard normal draws.
pub fn standard_normal(rng: &mut impl Rng) -> Point {
    (0..DIMENSION).map(|_| rng.sample(StandardNormal)).collect()
}

/// The Euclidean length of `v`.
pub fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cube_maps_the_bounds_and_back() {
        let known = gaitfarm_protocol::known_gait::known_gait();
        let unit = to_unit(&known);
        assert!(unit.iter().all(|x| (0.0..=1.0).contains(x)));
        let back = from_unit(&unit).genes();
        for (a, b) in back.iter().zip(known.genes()) {
            assert!((a - b).abs() < 1e-9, "{a} against {b}");
        }
        let mut wild = vec![f64::NAN, -3.0, 7.0];
        clamp(&mut wild);
        assert_eq!(wild, [0.0, 0.0, 1.0]);
        assert!(from_unit(&[2.0; DIMENSION]).validate().is_ok());
    }
}
