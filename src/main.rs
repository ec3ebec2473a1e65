//! `hardsoft`: the command-line program. Thin: parses arguments and calls
//! the validation crate.

use anyhow::Context;
use clap::{Parser, Subcommand};
use hardsoft_validation::{gates, report, run, scenes};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hardsoft",
    version,
    about = "Freely cooling granular gases: event-driven hard spheres (TC model) and soft-sphere MD from one initial state",
    long_about = "Freely cooling granular gases simulated two ways — event-driven hard spheres with the TC model and \
                  time-stepped soft spheres with a linear spring-dashpot — from one shared initial state, checked \
                  against each other and against kinetic theory.\n\nSCENE is a path to a TOML scene file or the name \
                  of a built-in scene (`hardsoft scenes` lists them)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene: write scene.toml, initial_state.txt, one CSV per engine
    /// (ed.csv, md.csv), summary.json and provenance.json into one folder.
    Run {
        /// Scene file (TOML) or built-in scene name.
        scene: String,
        /// Output folder [default: runs/<scene name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Start from this initial-state file (written by `hardsoft init` or
        /// an earlier run) instead of generating one.
        #[arg(long)]
        state: Option<PathBuf>,
        /// Overwrite a folder that already holds a run.
        #[arg(long)]
        force: bool,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// List the built-in scenes, one line each.
    Scenes,
    /// Write a LAMMPS or LIGGGHTS input deck and data file of the scene's
    /// shared initial state (same contact law and step as `[md]`), to run
    /// by hand.
    Export {
        /// `lammps` or `liggghts`.
        code: String,
        /// Scene file (TOML) or built-in scene name.
        scene: String,
        /// Folder for the deck (in.hardsoft) and data file (data.hardsoft).
        #[arg(long)]
        out: PathBuf,
        /// Use this initial-state file instead of generating one.
        #[arg(long)]
        state: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Run the validation gates: each engine against kinetic theory and
    /// against the other, with tolerances from statistics and measured
    /// theory error. Exit status 0 when every gate passes, 1 otherwise.
    Validate {
        /// `ci` (under 10 minutes on 2 cores) or `full` (adds larger systems).
        #[arg(long, default_value = "ci")]
        suite: String,
        /// Output folder: the gate runs, summary.json [default: runs/validate-<suite>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write a JUnit XML file, one testcase per gate.
        #[arg(long)]
        junit: Option<PathBuf>,
    },
    /// Render a report (report.html, report.md, plots as PNG and SVG): runs
    /// what the report needs and is missing, then compares the engines with
    /// theory and each other. SCENE is a built-in scene, `fig2` (Fig. 2 left
    /// and right), a scene file, or a finished run folder.
    Report {
        /// Scene file, built-in scene, `fig2`, or a run folder.
        scene: String,
        /// Output folder [default: reports/<name> (reports/<name>-quick with
        /// --quick); for a run folder, that folder].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Fewer replicas, a shorter τ range and smaller systems (under 2
        /// minutes for fig2); the report says so.
        #[arg(long)]
        quick: bool,
        /// Run LAMMPS/LIGGGHTS even where a recorded reference exists.
        #[arg(long)]
        rerun_references: bool,
        /// Work-precision diagrams for every scene with MD (default: only
        /// for fig2-right); `--work-precision false` leaves them out.
        #[arg(long)]
        work_precision: Option<bool>,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// Write only the shared initial state of a scene (lattice, velocities,
    /// elastic thermalization).
    Init {
        /// Scene file (TOML) or built-in scene name.
        scene: String,
        /// File to write the state to.
        #[arg(long)]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

fn main() -> ExitCode {
    match real_main() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("hardsoft: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// `Ok(false)`: ran, but a gate failed.
fn real_main() -> anyhow::Result<bool> {
    match Cli::parse().command {
        Command::Run { scene, out, state, force, quiet } => {
            let (name, scene) = scenes::load(&scene)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&name));
            let opts = run::RunOptions { out, state, force, progress: !quiet, break_tc_rule: false };
            let result = run::run(&name, &scene, &opts)?;
            println!("{}", run::describe(&result));
            Ok(true)
        }
        Command::Scenes => {
            for (name, _) in scenes::BUILTIN {
                let (_, s) = scenes::load(name)?;
                println!("{name:<14} {}", s.description.as_deref().unwrap_or(""));
            }
            for (name, parts) in report::COMPOSITES {
                println!("{name:<14} (hardsoft report only) the report of {}", parts.join(" and "));
            }
            Ok(true)
        }
        Command::Export { code, scene, out, state, quiet } => {
            let (_, scene) = scenes::load(&scene)?;
            let deck = run::export(&code, &scene, &out, state.as_deref(), !quiet)?;
            println!("{deck}");
            Ok(true)
        }
        Command::Validate { suite, out, junit } => {
            let s = gates::parse_suite(&suite)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("validate-{suite}")));
            let results = gates::validate(s, &out, gates::Faults::default(), None)?;
            let passed = gates::write_reports(&results, &out, junit.as_deref())?;
            print!("{}", gates::table(&results));
            Ok(passed)
        }
        Command::Report { scene, out, quick, rerun_references, work_precision, quiet } => {
            let opts = report::ReportOptions { out, quick, rerun_references, work_precision, progress: !quiet };
            let r = report::report(&scene, &opts)?;
            println!(
                "report written to {} and {} in {:.0} s; checks: {} passed, {} failed",
                r.html.display(),
                r.markdown.display(),
                r.wall_s,
                r.checks_passed,
                r.checks_failed
            );
            Ok(true)
        }
        Command::Init { scene, out, quiet } => {
            let (_, scene) = scenes::load(&scene)?;
            let text = run::initial_state_text(&scene, !quiet)?;
            hardsoft_validation::output::write_atomic(&out, text.as_bytes())
                .with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {} ({} particles, {}D)", out.display(), scene.particles, scene.dim);
            Ok(true)
        }
    }
}
