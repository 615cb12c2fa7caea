//! Do the production solver settings walk like a fine reference? The known gait's forward speed
//! under both, and over perturbed parameter sets the rank correlation of their speeds: the
//! evolution ranks parameter sets, so ranks are what must survive the coarser settings.
//! Each set is asked for more than it can step, so each walks at its own top speed. With
//! `--course`, each set also races the evaluation course under both (on `--course-seeds`
//! sensor seeds), and the rank correlation of the fitness the evolution selects by is given too.

use gaitfarm_cli::solver_args::SolverArgs;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_protocol::{GaitParams, WalkRequest, gait_params::GENE_NAMES};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Job, Outcome, Settings};
use gaitfarm_worker::in_process::evaluate_here;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// How many perturbed parameter sets besides the known gait
    #[arg(long, default_value_t = 10)]
    pub sets: usize,
    /// Largest relative change of each gene in a perturbed set
    #[arg(long, default_value_t = 0.2)]
    pub spread: f64,
    /// Seed of the perturbations
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Simulated seconds per walk; the speed is measured over all but the first two
    #[arg(long, default_value_t = 8.0)]
    pub seconds: f64,
    /// Forward speed requested (mm/s); the gait engine limits it to what each set can step, so
    /// the default measures each set's top speed
    #[arg(long, default_value_t = gaitfarm_protocol::walk::MAX_LINEAR_SPEED_MM_S)]
    pub request: f64,
    /// The settings under test
    #[command(flatten)]
    pub solver: SolverArgs,
    /// More parameter sets to compare (JSON files, such as runs' best sets), after the
    /// perturbed ones
    #[arg(long)]
    pub params: Vec<String>,
    /// Also race every set on the evaluation course (carpet, the paper's fitness) under both
    /// settings: about 3 s of CPU per set and seed, the races spread over every core (2.5 min
    /// for the default 11 sets on two)
    #[arg(long)]
    pub course: bool,
    /// How many sensor seeds (1, 2, ...) each set races on the course; the table and the rank
    /// correlations are of the means over them. One race is chaotic (its turns, aborts and the
    /// eye's estimates): on one to three seeds even two fine settings rank the fitness only 0.85
    /// to 0.88 alike, on eight 0.97 (docs/benchmarks.md, "Fidelity")
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub course_seeds: u64,
}

/// One evaluation run of `gait` (both parts) on the default course.
fn course_outcome(gait: GaitParams, settings: SolverSettings, seed: u64) -> anyhow::Result<Outcome> {
    let job = Job {
        forward_gait: gait,
        backward_gait: gait,
        seed,
        surface: Surface::Carpet,
        always_run_backward: false,
        body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
    };
    evaluate_here(&job, settings, &Settings::default())
}

/// A set's races on the course, averaged over its seeds.
struct CourseMean {
    combined: f64,
    xdot_mm_s: f64,
    zddot: f64,
    dphi_rad: f64,
    aborted: usize,
}

impl CourseMean {
    fn of(outcomes: &[Outcome]) -> Self {
        let mean = |f: fn(&Outcome) -> f64| outcomes.iter().map(f).sum::<f64>() / outcomes.len() as f64;
        Self {
            combined: mean(|o| o.combined),
            xdot_mm_s: mean(|o| o.forward.xdot_mm_s),
            zddot: mean(|o| o.forward.zddot),
            dphi_rad: mean(|o| o.forward.dphi_rad),
            aborted: outcomes.iter().filter(|o| o.aborted.is_some()).count(),
        }
    }
}

/// The course's outcomes of every set on `seeds` sensor seeds under the tested and the
/// reference settings, and their table. Every race is a robot of its own, so all of them share
/// the cores (rayon's pool) and come back in order: the numbers do not depend on the cores.
fn race_the_course(sets: &[GaitParams], tested: SolverSettings, seeds: u64) -> anyhow::Result<()> {
    let race = |settings: SolverSettings| -> anyhow::Result<Vec<CourseMean>> {
        sets.par_iter()
            .map(|set| {
                let outcomes: Vec<Outcome> = (1..=seeds)
                    .into_par_iter()
                    .map(|seed| course_outcome(*set, settings, seed))
                    .collect::<anyhow::Result<_>>()?;
                Ok(CourseMean::of(&outcomes))
            })
            .collect()
    };
    let (production, reference) = rayon::join(|| race(tested), || race(SolverSettings::REFERENCE));
    let (production, reference) = (production?, reference?);
    let on_seeds = if seeds == 1 { "seed 1".to_owned() } else { format!("the mean over seeds 1 to {seeds}") };
    println!("on the course ({on_seeds}): combined fitness, and forward xdot mm/s / zddot / dphi rad");
    println!("{:>4} {:>34} {:>34}", "set", "tested", "reference");
    let describe = |o: &CourseMean| {
        let aborted = match (o.aborted, seeds) {
            (0, _) => "  ".to_owned(),
            (_, 1) => " x".to_owned(),
            (n, _) => format!(" x{n}"),
        };
        format!("{:7.1}  {:5.1} / {:7.2e} / {:5.3}{aborted}", o.combined, o.xdot_mm_s, o.zddot, o.dphi_rad)
    };
    for (i, (a, b)) in production.iter().zip(&reference).enumerate() {
        println!("{i:>4} {:>34} {:>34}", describe(a), describe(b));
    }
    let fitness = |means: &[CourseMean]| means.iter().map(|o| o.combined).collect::<Vec<_>>();
    let speed = |means: &[CourseMean]| means.iter().map(|o| o.xdot_mm_s).collect::<Vec<_>>();
    // The fitness also carries the eye's errors and the abort threshold, which the physics
    // settings only nudge; the course speed is the physics' alone.
    println!(
        "rank correlation over all {} sets of the course fitness: {:.3} (x: aborted races); of the forward xdot: {:.3}",
        sets.len(),
        spearman(&fitness(&production), &fitness(&reference)),
        spearman(&speed(&production), &speed(&reference))
    );
    Ok(())
}

/// Forward speed (mm/s, ground truth) under a constant forward request, after a 2 s run-up;
/// 0 for a set that falls, NaN for one out of bounds.
pub fn forward_speed(gait: GaitParams, settings: SolverSettings, seconds: f64, request: f64) -> f64 {
    let walk = WalkRequest { forward_mm_s: request, ..WalkRequest::STAND };
    match super::top_speeds::measure_motion(gait, settings, walk, 2.0, seconds - 2.0) {
        Ok(motion) if motion.fell => 0.0,
        Ok(motion) => motion.forward_mm_s,
        Err(_) => f64::NAN,
    }
}

fn perturbed(rng: &mut impl Rng, spread: f64) -> GaitParams {
    let mut genes = known_gait().genes();
    for (gene, name) in genes.iter_mut().zip(GENE_NAMES) {
        // The leg phases define the trot; perturbing them makes a different gait, not a variant.
        if !name.starts_with("l_") {
            *gene *= 1.0 + rng.random_range(-spread..=spread);
        }
    }
    GaitParams::from_genes_clamped(genes)
}

/// Spearman's rank correlation (ties get their mean rank).
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    fn ranks(values: &[f64]) -> Vec<f64> {
        let mut order: Vec<usize> = (0..values.len()).collect();
        order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
        let mut ranks = vec![0.0; values.len()];
        let mut i = 0;
        while i < order.len() {
            let mut j = i;
            while j + 1 < order.len() && values[order[j + 1]] == values[order[i]] {
                j += 1;
            }
            for k in i..=j {
                ranks[order[k]] = (i + j) as f64 / 2.0;
            }
            i = j + 1;
        }
        ranks
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let n = a.len() as f64;
    let mean = (n - 1.0) / 2.0;
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - mean) * (y - mean)).sum();
    let var_a: f64 = ra.iter().map(|x| (x - mean).powi(2)).sum();
    let var_b: f64 = rb.iter().map(|y| (y - mean).powi(2)).sum();
    cov / (var_a * var_b).sqrt()
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let mut sets = vec![known_gait()];
    sets.extend((0..args.sets).map(|_| perturbed(&mut rng, args.spread)));
    for source in &args.params {
        sets.push(gaitfarm_cli::input_file::load_params(source)?);
    }
    let measure = |settings: SolverSettings| -> Vec<f64> {
        sets.par_iter().map(|s| forward_speed(*s, settings, args.seconds, args.request)).collect()
    };
    let tested = args.solver.settings();
    let (production, reference) = rayon::join(|| measure(tested), || measure(SolverSettings::REFERENCE));
    println!("request {:.0} mm/s forward", args.request);
    println!("tested:    {tested}");
    println!("reference: {}", SolverSettings::REFERENCE);
    println!("{:>4} {:>18} {:>18}", "set", "tested mm/s", "reference mm/s");
    for (i, (a, b)) in production.iter().zip(&reference).enumerate() {
        println!("{:>4} {a:>18.1} {b:>18.1}{}", i, if i == 0 { "   (known gait)" } else { "" });
    }
    let deviation = (production[0] - reference[0]) / reference[0] * 100.0;
    println!("known gait: the tested settings are {deviation:+.1} % off the reference (goal within 10 %)");
    println!(
        "rank correlation over all {} sets: {:.3} (goal at least 0.8)",
        sets.len(),
        spearman(&production, &reference)
    );
    if args.course {
        race_the_course(&sets, tested, args.course_seeds)?;
    }
    // A standing robot should stay where it is; a solver that does not converge lets it creep.
    for (name, settings) in [("tested", tested), ("reference", SolverSettings::REFERENCE)] {
        let motion = super::top_speeds::measure_motion(known_gait(), settings, WalkRequest::STAND, 1.0, 3.0)?;
        println!(
            "the known gait standing, {name} settings: drifts {:.1} mm/s forward, {:.1} mm/s left, {:.3} rad/s",
            motion.forward_mm_s, motion.left_mm_s, motion.turn_rad_s
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::spearman;

    #[test]
    fn spearman_of_monotone_and_reversed() {
        assert!((spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 35.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
    }
}
