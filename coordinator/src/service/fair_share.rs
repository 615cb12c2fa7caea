//! How a campaign shares its workers among its runs: stride scheduling. Every run has a pass
//! that grows by one over its weight with each job it is handed, and a worker that asks the
//! campaign gets a job of the run with the least pass that has one. A run that had nothing to
//! hand out for a while (waiting at its generation's barrier) comes back at the campaign's
//! current pass, not at its old one, so it does not take every worker until it has caught up.

#[derive(Debug, Clone)]
pub struct FairShare {
    weights: Vec<f64>,
    passes: Vec<f64>,
    /// The pass of the run handed the last job: where a run that comes back starts.
    now: f64,
}

impl FairShare {
    /// Runs with these weights (each positive and finite; the campaign checks them).
    pub fn new(weights: &[f64]) -> Self {
        Self { weights: weights.to_vec(), passes: vec![0.0; weights.len()], now: 0.0 }
    }

    /// The runs in the order to ask them for a job: the least pass first, ties by position.
    pub fn order(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.passes.len()).collect();
        order.sort_by(|&a, &b| self.pass(a).total_cmp(&self.pass(b)).then(a.cmp(&b)));
        order
    }

    /// One more run, starting at the campaign's current pass.
    pub fn push(&mut self, weight: f64) {
        self.weights.push(weight);
        self.passes.push(self.now);
    }

    /// Run `index` was handed a job.
    pub fn granted(&mut self, index: usize) {
        let pass = self.pass(index);
        self.now = pass;
        self.passes[index] = pass + 1.0 / self.weights[index];
    }

    fn pass(&self, index: usize) -> f64 {
        self.passes[index].max(self.now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hands `jobs` jobs to whichever of `open` runs comes first; returns each run's count.
    fn share(fair: &mut FairShare, open: &[bool], jobs: usize) -> Vec<usize> {
        let mut counts = vec![0; open.len()];
        for _ in 0..jobs {
            let run = fair.order().into_iter().find(|&r| open[r]).expect("a run with jobs");
            fair.granted(run);
            counts[run] += 1;
        }
        counts
    }

    #[test]
    fn runs_share_by_weight() {
        let mut fair = FairShare::new(&[1.0, 2.0, 1.0]);
        assert_eq!(share(&mut fair, &[true, true, true], 400), vec![100, 200, 100]);
    }

    #[test]
    fn a_run_back_from_its_barrier_gets_its_share_not_a_catch_up() {
        let mut fair = FairShare::new(&[1.0, 1.0]);
        assert_eq!(share(&mut fair, &[true, false], 50), vec![50, 0], "the other run waited at its barrier");
        assert_eq!(share(&mut fair, &[true, true], 20), vec![10, 10], "then the two share alike");
    }
}
