//! The robot's body changed from the command line: the leg servos' constants (to see what each
//! does to a walk, and to fit the ones no source gives; docs/robot-model.md, "The servos"), and
//! the factors of robust evaluation's body variants (to measure their ranges).

use gaitfarm_protocol::body::BodyVariant;
use gaitfarm_robot_sim::ers7::Drive;

#[derive(Debug, Clone, clap::Args)]
pub struct BodyArgs {
    /// The leg motors' torque at full duty standing still (N m) instead of the robot's; the
    /// servos' stiffness within their band goes with it
    #[arg(long, value_name = "N_M")]
    pub stall_torque: Option<f64>,
    /// The leg motors' no-load speed at the joint (rad/s) instead of the robot's
    #[arg(long, value_name = "RAD_S")]
    pub no_load_speed: Option<f64>,
    /// The leg motors' rotor inertia at the joint (kg m^2) instead of the robot's
    #[arg(long, value_name = "KG_M2")]
    pub armature: Option<f64>,
    /// The leg gear trains' viscous friction (N m s/rad) instead of the robot's
    #[arg(long, value_name = "N_M_S")]
    pub viscous_friction: Option<f64>,
    /// The leg gear trains' dry friction (N m) instead of the robot's
    #[arg(long, value_name = "N_M")]
    pub dry_friction: Option<f64>,
    /// A factor on every link's mass
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0)]
    pub mass: f64,
    /// A factor on the friction between the legs and the floor
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0)]
    pub paw_friction: f64,
    /// Motor frames by which the servos take their targets later than the engine's pipeline says
    #[arg(long, value_name = "FRAMES", default_value_t = 0)]
    pub extra_delay: u32,
}

/// The robot as it is: what the flags give when none is set.
impl Default for BodyArgs {
    fn default() -> Self {
        let nominal = BodyVariant::NOMINAL;
        Self {
            stall_torque: None,
            no_load_speed: None,
            armature: None,
            viscous_friction: None,
            dry_friction: None,
            mass: nominal.mass,
            paw_friction: nominal.paw_friction,
            extra_delay: nominal.extra_delay_frames,
        }
    }
}

impl BodyArgs {
    /// The body variant the factors give.
    pub fn body(&self) -> BodyVariant {
        BodyVariant {
            mass: self.mass,
            paw_friction: self.paw_friction,
            extra_delay_frames: self.extra_delay,
            ..BodyVariant::NOMINAL
        }
    }

    /// Refuses values no robot could have.
    pub fn validate(&self) -> anyhow::Result<()> {
        self.body().validate()?;
        let checks = [
            ("--stall-torque", self.stall_torque, 0.05, 20.0),
            ("--no-load-speed", self.no_load_speed, 0.1, 100.0),
            ("--armature", self.armature, 0.0, 0.1),
            ("--viscous-friction", self.viscous_friction, 0.0, 10.0),
            ("--dry-friction", self.dry_friction, 0.0, 1.0),
        ];
        for (flag, value, low, high) in checks {
            if let Some(v) = value.filter(|v| !(v.is_finite() && (low..=high).contains(v))) {
                anyhow::bail!("{flag} {v}: give a value from {low} to {high}");
            }
        }
        Ok(())
    }

    /// The same body as a job carries it (`Job::body`), each servo constant as a factor on the
    /// robot's own, for what races a job (`gaitfarm eval`). The viscous friction is not one of a
    /// job's factors, so it is refused here.
    pub fn variant(&self) -> anyhow::Result<BodyVariant> {
        self.validate()?;
        if let Some(v) = self.viscous_friction {
            anyhow::bail!(
                "--viscous-friction {v}: a race's robot varies by the factors of robust evaluation, which leave the viscous friction as it is"
            );
        }
        let leg = Drive::paper().servos[0];
        let factor = |value: Option<f64>, nominal: f64| value.map_or(1.0, |v| v / nominal);
        let variant = BodyVariant {
            stall_torque: factor(self.stall_torque, leg.stall_torque),
            no_load_speed: factor(self.no_load_speed, leg.no_load_speed),
            armature: factor(self.armature, leg.armature),
            dry_friction: factor(self.dry_friction, leg.dry_friction),
            ..self.body()
        };
        variant.validate()?;
        Ok(variant)
    }

    /// `drive` with its leg servos changed as asked.
    pub fn apply(&self, drive: Drive) -> Drive {
        drive.with_leg_servos(|servo| {
            if let Some(v) = self.stall_torque {
                servo.stall_torque = v;
            }
            if let Some(v) = self.no_load_speed {
                servo.no_load_speed = v;
            }
            if let Some(v) = self.armature {
                servo.armature = v;
            }
            if let Some(v) = self.viscous_friction {
                servo.viscous_friction = v;
            }
            if let Some(v) = self.dry_friction {
                servo.dry_friction = v;
            }
        })
    }

    /// The changed constants, for the heading of a table.
    pub fn describe(&self) -> String {
        let parts: Vec<String> = [
            self.stall_torque.map(|v| format!("stall torque {v} N m")),
            self.no_load_speed.map(|v| format!("no-load speed {v} rad/s")),
            self.armature.map(|v| format!("armature {v} kg m^2")),
            self.viscous_friction.map(|v| format!("viscous friction {v} N m s/rad")),
            self.dry_friction.map(|v| format!("dry friction {v} N m")),
        ]
        .into_iter()
        .flatten()
        .collect();
        let servos = if parts.is_empty() {
            "the robot's leg servos".to_owned()
        } else {
            format!("leg servos with {}", parts.join(", "))
        };
        let body = self.body();
        if body.is_nominal() { servos } else { format!("{servos}, body {body}") }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Command {
        #[command(flatten)]
        body: BodyArgs,
    }

    #[test]
    fn no_flag_and_the_default_are_both_the_robot_as_it_is() {
        let parsed = Command::parse_from(["bench"]).body;
        for body in [parsed, BodyArgs::default()] {
            assert!(body.body().is_nominal());
            body.validate().unwrap();
            assert_eq!(body.apply(Drive::paper()), Drive::paper());
        }
    }

    #[test]
    fn a_jobs_body_from_the_flags_gives_the_same_servos_as_the_flags_themselves() {
        let flags = [
            "bench",
            "--stall-torque",
            "0.95",
            "--no-load-speed",
            "30",
            "--armature",
            "0.004",
            "--dry-friction",
            "0.1",
            "--mass",
            "1.1",
            "--extra-delay",
            "2",
        ];
        let body = Command::parse_from(flags).body;
        let variant = body.variant().unwrap();
        let (from_factors, from_flags) = (Drive::paper().with_body(&variant), body.apply(Drive::paper()));
        for (a, b) in from_factors.servos.iter().zip(&from_flags.servos) {
            for (x, y) in [
                (a.stall_torque, b.stall_torque),
                (a.no_load_speed, b.no_load_speed),
                (a.armature, b.armature),
                (a.dry_friction, b.dry_friction),
            ] {
                assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{a:?} against {b:?}");
            }
        }
        assert_eq!((variant.mass, variant.extra_delay_frames), (1.1, 2));
        assert!(BodyArgs::default().variant().unwrap().is_nominal());
        let viscous = Command::parse_from(["bench", "--viscous-friction", "0.2"]).body;
        assert!(viscous.variant().unwrap_err().to_string().contains("--viscous-friction"));
    }

    #[test]
    fn a_stall_torque_changes_every_leg_servo_and_no_head_servo_and_nonsense_is_refused() {
        let body = Command::parse_from(["bench", "--stall-torque", "1.2"]).body;
        body.validate().unwrap();
        let (changed, paper) = (body.apply(Drive::paper()), Drive::paper());
        assert!(changed.servos[..12].iter().all(|s| s.stall_torque == 1.2));
        assert_eq!(changed.servos[12..], paper.servos[12..]);
        for bad in ["0", "-1", "NaN", "100"] {
            let body = Command::parse_from(["bench", &format!("--stall-torque={bad}")]).body;
            let error = body.validate().unwrap_err().to_string();
            assert!(error.contains("--stall-torque"), "{bad}: {error}");
        }
    }
}
