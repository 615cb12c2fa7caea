//! A calibration of a few boundary points, with real simulated measurements, reduces their
//! speed error.

use gaitfarm_coordinator::calibration::run::{CalibrationPlan, CalibrationRun, Phase};
use gaitfarm_protocol::calibration::CalibrationTable;
use gaitfarm_protocol::client_to_robot::Surface;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_protocol::walk_polar::{Heading, Normalisation};
use gaitfarm_robot_sim::world::SolverSettings;
use gaitfarm_worker::arc_measurement::{MeasureSettings, measure_arc};
use gaitfarm_worker::in_process::InProcess;

#[test]
fn calibrating_a_few_points_reduces_their_error() {
    let plan = CalibrationPlan {
        first_pass_speeds: Vec::new(),
        iterations: 3,
        headings: Some(vec![Heading::Walk { direction: 0, declination: 2 }, Heading::Turn { left: true }]),
        // Levels the known gait can walk: its top speed straight forward is about 150 mm/s.
        normalisation: Normalisation { linear_mm_s: 120.0, turn_rad_s: 0.9 },
        ..CalibrationPlan::default()
    };
    let start = CalibrationTable::uncalibrated(plan.normalisation);
    let mut run = CalibrationRun::new(plan, start, known_gait(), Surface::Carpet, 5);
    let runtime = tokio::runtime::Builder::new_current_thread().build().unwrap();
    let mut robot = InProcess::new(SolverSettings::PRODUCTION);
    let mut rounds = 0;
    while run.phase() != Phase::Done {
        let jobs = run.jobs().to_vec();
        assert_eq!(jobs.len(), 6, "two headings, three levels each");
        for (id, job) in jobs {
            let measured = runtime.block_on(measure_arc(&mut robot, &job, &MeasureSettings::default()));
            if let Err(error) = &measured {
                eprintln!("{id:?} {:?}: {error}", job.request);
            }
            run.submit(id, measured.ok());
        }
        rounds += 1;
    }
    assert_eq!(rounds, 4);
    let errors = run.errors();
    eprintln!("errors per round: {errors:?}");
    assert_eq!(errors.len(), 4);
    // Each adjustment moves every point halfway to its measured difference, which brings the
    // error down fast; once it is a few hundredths, a round can come out a little higher than
    // the one before (with the legs' bodies: 0.100, 0.038, 0.022, 0.025), never back up to the
    // first adjustment's.
    assert!(errors[1] < errors[0], "the first adjustment lowers the error: {errors:?}");
    assert!(errors[2..].iter().all(|&e| e < errors[1]), "later adjustments keep it lower: {errors:?}");
    assert!(errors[3] < 0.5 * errors[0], "three adjustments at least halve the error: {errors:?}");
    run.table().validate(&known_gait()).unwrap();
}
