//! Floor presets. The paper recalibrates the walk per surface, so surfaces differ where it
//! matters for walking: how well a paw grips.

use gaitfarm_protocol::client_to_robot::Surface;

/// Coulomb friction between paw and floor.
pub fn friction(surface: Surface) -> f32 {
    match surface {
        Surface::Carpet => 1.0,
        Surface::HardFloor => 0.45,
    }
}

/// Gray level of the floor in the camera image.
pub fn gray_level(surface: Surface) -> f32 {
    match surface {
        Surface::Carpet => 95.0,
        Surface::HardFloor => 125.0,
    }
}
