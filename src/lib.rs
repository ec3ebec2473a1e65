//! The commands of the `hardsoft` program: each plans the runs it needs,
//! has the runner make them, and hands the run folders to the checks and
//! the reports. `src/main.rs` only parses arguments and dispatches here.

pub mod commands;
pub mod exit;
