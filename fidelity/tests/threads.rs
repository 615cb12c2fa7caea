//! The benchmarks race their robots side by side on the cores (rayon's pool). Every robot is a
//! world of its own, so how many threads share the work must change no number.

use gaitfarm_fidelity::body_args::BodyArgs;
use gaitfarm_fidelity::top_speeds::envelope;
use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::evaluation::{Job, Outcome};
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::Settings;
use gaitfarm_worker::in_process::evaluate_here;
use rayon::prelude::*;

fn on_threads<R: Send>(threads: usize, work: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool").install(work)
}

#[test]
fn the_top_speeds_are_the_same_on_one_thread_and_on_four() {
    let measure = || envelope("default", known_gait(), SolverSettings::PRODUCTION, &BodyArgs::default(), 1.0, 1.0);
    let alone = on_threads(1, measure).expect("the known gait is in bounds");
    let shared = on_threads(4, measure).expect("the known gait is in bounds");
    assert_eq!(alone.speeds.len(), 10, "eight directions and two turns");
    assert!(alone.speeds[0].speed > 100.0, "the known gait walks forward: {:?}", alone.speeds[0]);
    let json = |speeds| serde_json::to_string(speeds).expect("serializes");
    assert_eq!(json(&alone.speeds), json(&shared.speeds));
}

#[test]
fn course_races_are_the_same_on_one_thread_and_on_three() {
    let race = || {
        (1..=3_u64)
            .into_par_iter()
            .map(|seed| {
                let gait = known_gait();
                let job = Job {
                    forward_gait: gait,
                    backward_gait: gait,
                    seed,
                    surface: Surface::Carpet,
                    always_run_backward: true,
                    body: BodyVariant::NOMINAL,
                };
                evaluate_here(&job, SolverSettings::PRODUCTION, &Settings::default()).expect("the race runs")
            })
            .collect::<Vec<Outcome>>()
    };
    let alone = on_threads(1, race);
    let shared = on_threads(3, race);
    assert!(alone.iter().all(|o| o.forward.xdot_mm_s > 100.0), "the known gait races: {alone:?}");
    assert_ne!(alone[0].forward, alone[1].forward, "the seeds give races of their own");
    // Wall times differ by nature; everything the robot did must not.
    let measured = |o: &Outcome| (o.forward, o.backward, o.combined, o.aborted.clone(), o.frames, o.simulated_s);
    assert_eq!(alone.iter().map(measured).collect::<Vec<_>>(), shared.iter().map(measured).collect::<Vec<_>>());
}
