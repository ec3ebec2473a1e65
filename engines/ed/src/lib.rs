//! Event-driven hard spheres with the TC model.
