//! Runs hardsoft scenes and writes their results; later also compares them
//! with kinetic theory and the LAMMPS/LIGGGHTS references, and renders
//! reports. Reaches the engines only through their public run/observe
//! interface.

pub mod gates;
pub mod md;
pub mod output;
pub mod reference;
pub mod report;
pub mod run;
pub mod scenes;
pub mod theory;
