//! Runs scenes, compares with theory and references.
