//! Runs hardsoft scenes and writes their results; later also compares them
//! with kinetic theory and the LAMMPS/LIGGGHTS references, and renders
//! reports. Reaches the engines only through their public run/observe
//! interface.

pub mod bench;
pub mod calibrate;
pub mod checkpoint;
pub mod clusters;
pub mod gates;
pub mod limits;
pub mod md;
pub mod output;
pub mod recorded;
pub mod reference;
pub mod report;
pub mod run;
pub mod scenes;
pub mod snapshot;
pub mod stress;
pub mod theory;
