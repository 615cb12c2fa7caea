//! The floor presets as a command-line value.

use gaitfarm_protocol::client_to_robot::Surface;

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SurfaceArg {
    Carpet,
    HardFloor,
}

impl From<SurfaceArg> for Surface {
    fn from(s: SurfaceArg) -> Surface {
        match s {
            SurfaceArg::Carpet => Surface::Carpet,
            SurfaceArg::HardFloor => Surface::HardFloor,
        }
    }
}
