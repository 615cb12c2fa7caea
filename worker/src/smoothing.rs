//! Steadies the single-image pose estimates, as the paper's PID smoothing does: a tracking loop
//! whose state (pose and velocity) is pulled toward each measurement by a proportional gain and
//! whose velocity integrates the error. Between measurements (frames without the pattern) the
//! state coasts on its velocity. Measurements far off the track are taken as misdetections.

use gaitfarm_protocol::sensors::{Pose2, wrap_angle};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Share of the error taken into the pose at each measurement.
    pub proportional: f64,
    /// Share of the error (per second of the measurement interval) taken into the velocity.
    pub integral: f64,
    /// Errors beyond these are rejected: millimetres, radians.
    pub gate_mm: f64,
    pub gate_rad: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self { proportional: 0.3, integral: 0.03, gate_mm: 250.0, gate_rad: 0.5 }
    }
}

#[derive(Debug, Clone)]
pub struct Smoother {
    gains: Gains,
    pose: Option<Pose2>,
    /// mm/s, mm/s, rad/s in the world frame.
    velocity: [f64; 3],
    time_s: f64,
    /// Consecutive rejected measurements: after a few the track is re-seeded, since then the
    /// track, not the measurements, is likely wrong.
    rejected_in_a_row: u32,
}

impl Smoother {
    pub fn new(gains: Gains) -> Self {
        Self { gains, pose: None, velocity: [0.0; 3], time_s: 0.0, rejected_in_a_row: 0 }
    }

    /// The smoothed pose at `time_s`, coasting from the last update.
    pub fn predict(&self, time_s: f64) -> Option<Pose2> {
        let pose = self.pose?;
        let dt = time_s - self.time_s;
        Some(Pose2 {
            x_mm: pose.x_mm + self.velocity[0] * dt,
            y_mm: pose.y_mm + self.velocity[1] * dt,
            theta_rad: wrap_angle(pose.theta_rad + self.velocity[2] * dt),
        })
    }

    /// Tells the track the robot stands: its velocity is zero from now on, until measurements
    /// say otherwise.
    pub fn halt(&mut self) {
        self.velocity = [0.0; 3];
    }

    /// The track's speed over the floor (mm/s).
    pub fn speed_mm_s(&self) -> f64 {
        self.velocity[0].hypot(self.velocity[1])
    }

    /// Takes a measurement (or none, for a frame without the pattern) and returns whether it
    /// was used.
    pub fn update(&mut self, time_s: f64, measured: Option<Pose2>) -> bool {
        let predicted = self.predict(time_s);
        let dt = (time_s - self.time_s).max(1e-6);
        self.time_s = time_s;
        let Some(z) = measured else {
            self.pose = predicted;
            return false;
        };
        let Some(p) = predicted else {
            self.pose = Some(z);
            return true;
        };
        let error = [z.x_mm - p.x_mm, z.y_mm - p.y_mm, wrap_angle(z.theta_rad - p.theta_rad)];
        let g = self.gains;
        if (error[0].hypot(error[1]) > g.gate_mm || error[2].abs() > g.gate_rad) && self.rejected_in_a_row < 5 {
            self.rejected_in_a_row += 1;
            self.pose = Some(p);
            return false;
        }
        if self.rejected_in_a_row >= 5 {
            self.rejected_in_a_row = 0;
            self.pose = Some(z);
            self.velocity = [0.0; 3];
            return true;
        }
        self.rejected_in_a_row = 0;
        self.pose = Some(Pose2 {
            x_mm: p.x_mm + g.proportional * error[0],
            y_mm: p.y_mm + g.proportional * error[1],
            theta_rad: wrap_angle(p.theta_rad + g.proportional * error[2]),
        });
        for (v, e) in self.velocity.iter_mut().zip(error) {
            *v += g.integral * e / dt;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn tracks_a_steady_walk_and_averages_the_noise() {
        let mut smoother = Smoother::new(Gains::default());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut raw, mut smooth) = (0.0, 0.0);
        let frames = 300;
        for k in 0..frames {
            let t = k as f64 / 30.0;
            let truth = -1500.0 + 250.0 * t;
            let noise = rng.random_range(-40.0..40.0);
            smoother.update(t, Some(Pose2 { x_mm: truth + noise, y_mm: 0.0, theta_rad: 0.0 }));
            if k > 60 {
                raw += noise.abs();
                smooth += (smoother.predict(t).unwrap().x_mm - truth).abs();
            }
        }
        assert!(smooth < raw * 0.6, "smoothed error {smooth} vs raw {raw}");
        // The velocity was learned: coasting half a second stays close.
        let t = (frames - 1) as f64 / 30.0 + 0.5;
        let coasted = smoother.predict(t).unwrap().x_mm;
        assert!((coasted - (-1500.0 + 250.0 * t)).abs() < 60.0, "coasted to {coasted}");
    }

    #[test]
    fn a_wild_measurement_is_rejected() {
        let mut smoother = Smoother::new(Gains::default());
        smoother.update(0.0, Some(Pose2 { x_mm: -1000.0, y_mm: 0.0, theta_rad: 0.0 }));
        assert!(!smoother.update(0.033, Some(Pose2 { x_mm: 500.0, y_mm: 0.0, theta_rad: 0.0 })));
        assert!((smoother.predict(0.033).unwrap().x_mm + 1000.0).abs() < 1.0);
    }
}
