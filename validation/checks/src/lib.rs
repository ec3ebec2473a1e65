//! Checks of run folders: kinetic theory (Haff's law, the J equation), the
//! validation gates as data, and the calibration analysis. Reads run
//! folders, never runs a simulation.

pub mod calibration;
pub mod calibration_layout;
pub mod calibration_map;
pub mod gates;
pub mod jcheck;
pub mod theory;
