//! Evaluation runs in this process: the known gait follows the course, a faster gait races it
//! faster, a bad gait is aborted, and the same seed gives the same outcome.

use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::evaluation::{Job, Outcome, PartName, Settings, evaluate};
use gaitfarm_worker::in_process::InProcess;

fn run(job: &Job) -> Outcome {
    run_with(job, &Settings::default())
}

fn run_with(job: &Job, settings: &Settings) -> Outcome {
    let runtime = tokio::runtime::Builder::new_current_thread().build().unwrap();
    runtime.block_on(async {
        let mut robot = InProcess::new(SolverSettings::PRODUCTION);
        evaluate(&mut robot, job, settings, None).await.unwrap()
    })
}

fn known(seed: u64) -> Job {
    Job {
        forward_gait: known_gait(),
        backward_gait: known_gait(),
        seed,
        surface: Surface::Carpet,
        always_run_backward: false,
        body: gaitfarm_protocol::body::BodyVariant::NOMINAL,
    }
}

#[test]
fn the_known_gait_follows_the_course() {
    let outcome = run(&known(1));
    assert!(outcome.aborted.is_none(), "{:?}", outcome.aborted);
    let (forward, backward) = (outcome.forward, outcome.backward.unwrap());
    // Bounds stated here: within 35 mm of the path forward (a racing target half a metre ahead
    // cuts the course's curves a little), 40 mm backward, the pattern seen in at least 95 % of
    // frames, on course most of the way, and heading within 0.2 rad of the path's on average
    // (0.154 at the production settings, 0.090 under the fine reference: `gaitfarm eval
    // --substeps 16 --iterations 4`).
    assert!(forward.dy_mm < 35.0 && backward.dy_mm < 40.0, "dy {} / {}", forward.dy_mm, backward.dy_mm);
    assert!(forward.p_blind < 0.05 && backward.p_blind < 0.05);
    assert!(
        forward.xdot_mm_s > 120.0 && backward.xdot_mm_s > 100.0,
        "xdot {} / {}",
        forward.xdot_mm_s,
        backward.xdot_mm_s
    );
    assert!(forward.dphi_rad < 0.2, "dphi {}", forward.dphi_rad);
    // It finishes both paths before their 10 s are up, and stands half a second between them.
    assert!(forward.seconds < 10.0 && backward.seconds < 10.0, "{} s / {} s", forward.seconds, backward.seconds);
    assert!(
        outcome.frames < 615 && outcome.frames >= forward.frames + backward.frames + 15,
        "{} frames",
        outcome.frames
    );
}

#[test]
fn a_gait_that_walks_faster_on_the_straight_races_the_course_faster() {
    // The known gait with a shorter step: the same strokes (the legs' reach bounds them, see
    // robot-sim's step_limits) in less time, so it plans and walks faster.
    let known_gait = known_gait();
    let quicker = GaitParams { step_frames: 44.0, ..known_gait };
    let straight = |gait: GaitParams| {
        let request = gaitfarm_protocol::WalkRequest { forward_mm_s: 800.0, ..gaitfarm_protocol::WalkRequest::STAND };
        gaitfarm_robot_sim::step_limits::steppable(&gait, request).forward_mm_s
    };
    assert!(straight(quicker) > 1.2 * straight(known_gait), "{} vs {}", straight(quicker), straight(known_gait));
    let slow = run(&known(1));
    let fast = run(&Job { forward_gait: quicker, backward_gait: quicker, ..known(1) });
    for (part, slow, fast) in
        [("forward", slow.forward, fast.forward), ("backward", slow.backward.unwrap(), fast.backward.unwrap())]
    {
        assert!(
            fast.xdot_mm_s > slow.xdot_mm_s + 20.0,
            "{part}: xdot {:.1} for the quicker gait against {:.1}",
            fast.xdot_mm_s,
            slow.xdot_mm_s
        );
    }
}

#[test]
fn a_bad_gait_is_aborted_with_what_was_measured() {
    // A bound (both front legs lift together, then both hind legs) with little ground time and
    // high steps: it cannot keep up, shakes and strays. With the abort threshold at zero (the
    // default, -150, is for gaits far worse) it is aborted after 3 s; the known gait is not.
    let settings = Settings { abort_below: 0.0, ..Settings::default() };
    let bad = GaitParams {
        lift_phase: [0.0, 0.0, 0.5, 0.5],
        gp_f: 0.3,
        gp_h: 0.3,
        h_f: 40.0,
        h_h: 40.0,
        step_frames: 60.0,
        ..known_gait()
    };
    let outcome = run_with(&Job { forward_gait: bad, ..known(1) }, &settings);
    let abort = outcome.aborted.expect("the run was aborted");
    assert_eq!(abort.part, PartName::Forward);
    assert!(outcome.backward.is_none());
    assert!(outcome.forward.frames > 0 && outcome.forward.fitness < settings.abort_below);
    assert!(outcome.frames < 300);
    // With two populations the backward individual still gets its own run.
    let both = run_with(&Job { forward_gait: bad, always_run_backward: true, ..known(1) }, &settings);
    assert_eq!(both.aborted.as_ref().map(|a| a.part), Some(PartName::Forward));
    assert_eq!(both.forward, outcome.forward);
    let backward = both.backward.expect("the backward part ran");
    assert!(backward.frames >= 150 && backward.fitness > settings.abort_below, "{backward:?}");
}

#[test]
fn the_same_seed_gives_the_same_outcome() {
    let (mut a, mut b) = (run(&known(7)), run(&known(7)));
    a.wall_s = 0.0;
    b.wall_s = 0.0;
    assert_eq!(a, b);
    let mut c = run(&known(8));
    c.wall_s = 0.0;
    assert_ne!(a, c, "another seed gives other noise");
}
