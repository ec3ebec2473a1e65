//! `hardsoft`: the command-line program. Thin: parses arguments and
//! dispatches to the commands (`hardsoft::commands`) and the runner.

use anyhow::Context;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use hardsoft::commands::{calibrate, reference as recorded, report, validate as gates};
use hardsoft::exit;
use hardsoft_reference::scenes;
use hardsoft_runner::{bench, run};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// The exit statuses (docs/manual.md#exit-status), as `--help` lists them.
macro_rules! exit_status_help {
    () => {
        "Exit status:\n  0    all good\n  1    a check or gate failed (validate; report and calibrate only with \
         --strict)\n  2    bad input or usage (scene, state file, option, a folder in use)\n  3    a run stopped by \
         a guard (overlap, inelastic collapse, instability)\n  4    an internal or I/O error\n  130  stopped by \
         SIGINT, after writing the checkpoint\n  143  stopped by SIGTERM, after writing the checkpoint"
    };
}

#[derive(Parser)]
#[command(
    name = "hardsoft",
    about = "Freely cooling granular gases: event-driven hard spheres (TC model) and soft-sphere MD from one initial state",
    long_about = "Freely cooling granular gases simulated two ways — event-driven hard spheres with the TC model and \
                  time-stepped soft spheres with a linear spring-dashpot — from one shared initial state, checked \
                  against each other and against kinetic theory.\n\nSCENE is a path to a TOML scene file or the name \
                  of a built-in scene (`hardsoft scenes` lists them).",
    after_help = exit_status_help!(),
    after_long_help = concat!(
        "Environment:\n  HARDSOFT_SIMD=portable|avx2|avx512  force the engines' SIMD path (default: the widest \
         this CPU has; every path gives the same numbers to the last bit)\n\n",
        exit_status_help!()
    )
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Off a terminal (a batch job, a pipe), print a progress line per task
    /// on stderr every SECONDS: the task, tau, collisions or steps, rate
    /// and time left (--quiet silences them).
    #[arg(long, global = true, value_name = "SECONDS", default_value_t = 30.0)]
    progress_every: f64,
}

/// A reference code, or both.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum CodeChoice {
    Lammps,
    Liggghts,
    All,
}

/// A reference code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Code {
    Lammps,
    Liggghts,
}

impl Code {
    fn name(self) -> &'static str {
        match self {
            Code::Lammps => "lammps",
            Code::Liggghts => "liggghts",
        }
    }
}

/// A suite of validation gates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum SuiteChoice {
    /// Under 10 minutes on 2 cores.
    Ci,
    /// Adds larger systems.
    Full,
    /// The stability matrix of edge cases: each row must pass with its
    /// measured error inside its bound, or refuse clearly.
    Stress,
}

/// An engine to time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum BenchEngineChoice {
    Ed,
    Md,
}

#[derive(Subcommand)]
enum ReferenceAction {
    /// Run the code on the scene (its engines reduced to the code) and write
    /// the recording into DATA/<scene>/<code>/: series, deck, command,
    /// version and scene.
    Record {
        /// Scene file (TOML) or built-in scene name.
        scene: String,
        /// The code to record.
        #[arg(long, value_enum, default_value_t = CodeChoice::All)]
        code: CodeChoice,
        /// Folder of the recordings.
        #[arg(long, default_value = hardsoft_reference::recorded::DATA_DIR)]
        data: PathBuf,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// Run the code afresh and print how far it is from the recording
    /// (largest relative difference of E), with both versions.
    Compare {
        /// Built-in scene name (or the scene folder name in DATA).
        scene: String,
        /// The code to compare.
        #[arg(long, value_enum, default_value_t = CodeChoice::All)]
        code: CodeChoice,
        /// Folder of the recordings [default: the ones embedded in this binary].
        #[arg(long)]
        data: Option<PathBuf>,
        /// Folder for the fresh runs [default: runs/reference-compare-<scene>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
}

fn codes(code: CodeChoice) -> Vec<hardsoft_reference::ReferenceCode> {
    use hardsoft_reference::ReferenceCode;
    match code {
        CodeChoice::All => ReferenceCode::ALL.to_vec(),
        CodeChoice::Lammps => vec![ReferenceCode::Lammps],
        CodeChoice::Liggghts => vec![ReferenceCode::Liggghts],
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene: write scene.toml, initial_state.txt, one CSV per engine
    /// (ed.csv, md.csv), summary.json and provenance.json into one folder.
    ///
    /// A run writes a checkpoint into DIR/checkpoint/ every `[output]
    /// checkpoint_minutes` (default 10) and on SIGINT/SIGTERM (a second
    /// signal ends it at once); `hardsoft run --resume DIR` continues it to
    /// the same data files an uninterrupted run writes.
    Run {
        /// Scene file (TOML) or built-in scene name.
        #[arg(required_unless_present = "resume")]
        scene: Option<String>,
        /// Continue the interrupted run in DIR from its checkpoint (scene and
        /// options are the ones it was started with).
        #[arg(
            long,
            value_name = "DIR",
            conflicts_with_all = ["scene", "out", "state", "frame", "force", "rerun_references", "shard"]
        )]
        resume: Option<PathBuf>,
        /// Output folder [default: runs/<scene name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Start from this file instead of generating a state: a state file
        /// (written by `hardsoft init` or an earlier run), extended XYZ, a
        /// LAMMPS data file or a LAMMPS/LIGGGHTS dump, recognised by content.
        #[arg(long)]
        state: Option<PathBuf>,
        /// The frame of a multi-frame --state file, from 0 [default: the last].
        #[arg(long, value_name = "K", requires = "state")]
        frame: Option<usize>,
        /// Overwrite a folder that already holds a run.
        #[arg(long)]
        force: bool,
        /// No progress bars or lines.
        #[arg(long)]
        quiet: bool,
        /// Run LAMMPS/LIGGGHTS even where a recording of the same work is in
        /// reference/data/.
        #[arg(long)]
        rerun_references: bool,
        /// Run only the K-th of M slices of the run's tasks (replica × case ×
        /// engine), balanced by estimated cost, into a shard folder (shard.json
        /// lists its tasks); put the M shards together with `hardsoft merge`.
        /// An interrupted shard continues with `--resume DIR`.
        #[arg(long, value_name = "K/M")]
        shard: Option<hardsoft_runner::shard::Shard>,
        #[command(flatten)]
        sets: Sets,
    },
    /// Put the shards of one run (`hardsoft run SCENE --shard K/M`, K = 1..M)
    /// together into OUT: the folder a single `hardsoft run` writes, every
    /// data file byte-identical; provenance.json lists the shards
    /// (`merged_from`). Shards of another scene or build, missing or
    /// duplicated tasks are refused, naming them, and nothing is written.
    Merge {
        /// The merged run's folder (must not exist, or be empty).
        out: PathBuf,
        /// The shard folders, in any order.
        #[arg(required = true, value_name = "SHARD_DIR")]
        shards: Vec<PathBuf>,
    },
    /// Recorded LAMMPS/LIGGGHTS runs of built-in scenes (reference/data/).
    Reference {
        #[command(subcommand)]
        action: ReferenceAction,
    },
    /// List the built-in scenes, one line each; `--print NAME` prints one
    /// scene's TOML file with its comments, to start a scene of your own.
    Scenes {
        /// Print this built-in scene's TOML file.
        #[arg(long, value_name = "NAME")]
        print: Option<String>,
    },
    /// Write a LAMMPS or LIGGGHTS input deck and data file of the scene's
    /// shared initial state (same contact law and step as `[md]`), to run
    /// by hand.
    Export {
        /// The code the deck is for.
        #[arg(value_enum)]
        code: Code,
        /// Scene file (TOML) or built-in scene name.
        scene: String,
        /// Folder for the deck (in.hardsoft) and data file (data.hardsoft).
        #[arg(long)]
        out: PathBuf,
        /// Use this initial-state file instead of generating one.
        #[arg(long)]
        state: Option<PathBuf>,
        /// No progress bar or lines.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        sets: Sets,
    },
    /// Run the validation gates: each engine against kinetic theory and
    /// against the other, with tolerances from statistics and measured
    /// theory error. Each gate is printed as it finishes; a gate whose run
    /// fails is an error and the others still run. Exit status 0 when
    /// every gate passes, 1 otherwise.
    Validate {
        /// The suite of gates.
        #[arg(long, value_enum, default_value_t = SuiteChoice::Ci)]
        suite: SuiteChoice,
        /// Output folder: the gate runs, summary.json [default: runs/validate-<suite>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write a JUnit XML file, one testcase per gate.
        #[arg(long)]
        junit: Option<PathBuf>,
        /// No progress lines (the gates are still printed).
        #[arg(long)]
        quiet: bool,
        /// Print the suite's gates (id, metric, tolerance, scenes, reason)
        /// and run nothing, like pytest's `--collect-only`.
        #[arg(long)]
        list: bool,
    },
    /// Time one engine on a freshly prepared gas (state preparation and
    /// engine set-up outside the timed part): ED in binary collisions per
    /// CPU second, MD in atom-steps per second; `--vs lammps` runs LAMMPS
    /// on the same state and step and prints the ratio.
    Bench(BenchArgs),
    /// Measure the factor alpha for which ED with the TC contact time
    /// alpha*t_c cools like MD with contact duration t_c, for each [md]
    /// contact time of the scene (and the [calibrate] volume fractions and
    /// restitutions), with a jackknife interval over replicas; writes
    /// calibration.csv and calibration.json.
    Calibrate {
        /// Scene file (TOML) or built-in scene name (e.g. calibrate-fig2).
        scene: String,
        /// Output folder [default: runs/calibrate-<scene name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Overwrite an earlier calibration in the folder.
        #[arg(long)]
        force: bool,
        /// No progress bars or lines.
        #[arg(long)]
        quiet: bool,
        /// Run only shard K/M of the calibration's runs (dealt by estimated
        /// cost over all of them) into OUT/shards/K/, and print the `hardsoft
        /// merge` commands; once merged, the command without --shard only fits.
        #[arg(long, value_name = "K/M")]
        shard: Option<hardsoft_runner::shard::Shard>,
        /// Exit status 1 when a point's optimum lies at the edge of the alpha
        /// grid (its interval is then censored).
        #[arg(long)]
        strict: bool,
        #[command(flatten)]
        sets: Sets,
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
        /// Leave the work-precision diagrams out (`--work-precision false`).
        #[arg(long, conflicts_with = "work_precision")]
        no_work_precision: bool,
        /// Embed every plot in report.html, so that the file alone shows
        /// them (to mail it, or attach it to a CI run).
        #[arg(long)]
        single_file: bool,
        /// Exit status 1 when a check of the report fails (without it a
        /// failed check is a finding of the report, status 0).
        #[arg(long)]
        strict: bool,
        /// No progress bars or lines.
        #[arg(long)]
        quiet: bool,
        /// Run only shard K/M of the report's runs (dealt by estimated cost
        /// over all of them) into OUT/shards/K/, and print the `hardsoft
        /// merge` commands; once merged, the command without --shard only
        /// renders.
        #[arg(long, value_name = "K/M")]
        shard: Option<hardsoft_runner::shard::Shard>,
        #[command(flatten)]
        sets: Sets,
    },
    /// Bring the log of a LAMMPS or LIGGGHTS run of an exported deck (run
    /// by hand, on any machine, on any number of MPI ranks) back as the
    /// code's series (lammps.csv / liggghts.csv), checked against the scene
    /// and the initial state's SHA-256 that the deck wrote into the log.
    Import(ImportArgs),
    /// Write Slurm scripts that run a scene's shards as a job array and
    /// merge them: OUT/slurm/shards.sbatch (task K runs `hardsoft run SCENE
    /// --shard K/M --out OUT/shards/K`), merge.sbatch (`hardsoft merge
    /// OUT/merged OUT/shards/*`) and submit.sh (the array, then the merge
    /// with afterok on it). For a composite report (fig1, fig2, fig4), or
    /// with --report / --calibrate, task K runs `hardsoft report|calibrate
    /// SCENE --out OUT --shard K/M`, and the merge job merges each of its
    /// runs into its folder under OUT and then runs the command without
    /// --shard (which only renders or fits). A shard warned before its time
    /// limit or preempted writes its checkpoint and requeues itself; on
    /// restart it resumes. Assumes a filesystem shared by the nodes.
    Slurm(SlurmArgs),
    /// Write only the shared initial state of a scene (lattice, velocities,
    /// elastic thermalization).
    Init {
        /// Scene file (TOML) or built-in scene name.
        scene: String,
        /// File to write the state to.
        #[arg(long)]
        out: PathBuf,
        /// Take the state from this file (extended XYZ, LAMMPS data or dump,
        /// or a state file), checked against the scene, instead of generating it.
        #[arg(long, value_name = "FILE")]
        from: Option<PathBuf>,
        /// The frame of a multi-frame --from file, from 0 [default: the last].
        #[arg(long, value_name = "K", requires = "from")]
        frame: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

// The options of `hardsoft import` (its help text is the variant's).
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("target").required(true).args(["out", "into"])))]
struct ImportArgs {
    /// `lammps` or `liggghts`.
    code: String,
    /// The code's log (log.lammps / log.liggghts) of a deck written by
    /// `hardsoft export`.
    log: PathBuf,
    /// Check the deck against this scene (file or built-in name) [default:
    /// the scene the deck carries].
    #[arg(long)]
    scene: Option<String>,
    /// Write a new run folder holding the code's series.
    #[arg(long, value_name = "RUN_DIR")]
    out: Option<PathBuf>,
    /// Add the series to this finished run folder (same scene and initial
    /// state, one replica, no sweep), e.g. the ED run, so that `hardsoft
    /// report RUN_DIR` compares them.
    #[arg(long, value_name = "RUN_DIR")]
    into: Option<PathBuf>,
}

// The options of `hardsoft slurm` (its help text is the variant's).
#[derive(clap::Args)]
struct SlurmArgs {
    /// Scene file (TOML), built-in scene name, or a composite report (fig1,
    /// fig2, fig4: as with --report).
    scene: String,
    /// M: the number of shards, one array task each (at most the tasks,
    /// replicas × cases × engines, of the scene or of all the runs of the
    /// report or calibration).
    #[arg(long, value_name = "M")]
    shards: usize,
    /// Shard `hardsoft report SCENE` (its scene's and work-precision runs)
    /// instead of `hardsoft run SCENE`; OUT is the report's folder
    /// [default: reports/<name>, reports/<name>-quick with --quick].
    #[arg(long, conflicts_with = "calibrate")]
    report: bool,
    /// Shard `hardsoft calibrate SCENE` (the MD sweeps and ED alpha grids of
    /// every point); OUT is the calibration's folder [default:
    /// runs/calibrate-<name>].
    #[arg(long)]
    calibrate: bool,
    /// The quick report (`hardsoft report --quick`): with --report or a
    /// composite only.
    #[arg(long)]
    quick: bool,
    /// Slurm partition of both jobs [default: the cluster's default].
    #[arg(long, value_name = "P")]
    partition: Option<String>,
    /// Time limit of each task and of the merge, HH:MM:SS or D-HH:MM:SS
    /// (over 4 minutes: the tasks are warned 120 s before it) [default: the
    /// partition's].
    #[arg(long, value_name = "HH:MM:SS")]
    time: Option<String>,
    /// CPUs per array task (the engines' threads).
    #[arg(long, value_name = "C", default_value_t = 1)]
    cpus: usize,
    /// Folder of the scripts (OUT/slurm), the shards (OUT/shards/K) and the
    /// merged run (OUT/merged) [default: runs/<scene name>-slurm]; for a
    /// report or calibration its output folder (see --report,
    /// --calibrate). On a filesystem every node sees.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// The hardsoft binary the jobs run [default: this one]; the variable
    /// HARDSOFT overrides it when the jobs run.
    #[arg(long, value_name = "PATH")]
    hardsoft: Option<PathBuf>,
    /// Requeues of a task after a checkpointed stop, at most (the variable
    /// HARDSOFT_MAX_REQUEUES overrides it when the jobs run).
    #[arg(long, value_name = "N", default_value_t = 20)]
    max_requeues: u32,
    /// Also run submit.sh (sbatch must be on PATH) and print the job ids.
    #[arg(long)]
    submit: bool,
    #[command(flatten)]
    sets: Sets,
}

/// `--set KEY=VALUE`, repeatable.
#[derive(clap::Args, Clone, Debug, Default)]
struct Sets {
    /// Change one scene key before the scene is checked (repeatable; dotted
    /// keys for sections, e.g. `--set md.steps_per_contact=100`); the value
    /// is TOML, or a string. Checked as the same key in the file is.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

// The options of `hardsoft bench` (its help text is the variant's).
#[derive(clap::Args)]
struct BenchArgs {
    /// The engine to time.
    #[arg(value_enum)]
    engine: BenchEngineChoice,
    /// Dimension, 2 or 3.
    #[arg(long, default_value_t = 3)]
    dim: usize,
    /// Number of particles.
    #[arg(long, default_value_t = 8788)]
    n: usize,
    /// Volume (area) fraction ν.
    #[arg(long, default_value_t = 0.25)]
    nu: f64,
    /// Normal restitution r (1 = elastic).
    #[arg(long, default_value_t = 1.0)]
    restitution: f64,
    /// Contact time over t_E(0): TC contact time for ED [default 0],
    /// soft contact duration for MD [default 0.01].
    #[arg(long)]
    tau_c0: Option<f64>,
    /// ED: binary collisions to time [default: 100 per particle].
    #[arg(long)]
    collisions: Option<u64>,
    /// ED: run to this scaled time τ instead, timing each tenth of it.
    #[arg(long)]
    tau: Option<f64>,
    /// MD: steps to time [default: 2000].
    #[arg(long)]
    steps: Option<u64>,
    /// MD: steps per contact, t_c/dt.
    #[arg(long, default_value_t = 50.0)]
    steps_per_contact: f64,
    /// Elastic thermalizing collisions per particle in the state's
    /// preparation (scene key `thermalize_collisions`) [default: the
    /// scene default, 100]; fewer make large states quick to prepare.
    #[arg(long)]
    thermalize: Option<f64>,
    /// Threads for the engine.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Seed of the initial state.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repeats, each from the same state; medians are reported.
    #[arg(long, default_value_t = 1)]
    repeats: usize,
    /// MD: also run `lammps` (gran/hooke, one process) or `liggghts` on
    /// the same state and step, alternating with ours.
    #[arg(long, value_enum)]
    vs: Option<Code>,
    /// Keep the reference deck and log in this folder.
    #[arg(long)]
    work: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    hardsoft_runner::bench::release_large_arrays();
    match real_main() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(exit::CHECK_FAILED),
        Err(e) => {
            let status = exit::status(&e);
            match e.chain().find_map(|c| c.downcast_ref::<hardsoft_runner::checkpoint::Interrupted>()) {
                Some(i) => eprintln!("hardsoft: {i}"),
                None if exit::is_stop(status) => eprintln!("hardsoft: {e:#}"),
                None => eprintln!("hardsoft: error: {e:#}"),
            }
            ExitCode::from(status)
        }
    }
}

/// `--version`: the version, the commit it was built from and the SIMD
/// path the engines take on this CPU.
fn long_version() -> &'static str {
    let simd = hardsoft_core::SimdPath::chosen().map_or_else(|e| format!("none ({e})"), |p| p.name().to_string());
    let v =
        format!("{} (commit {}, SIMD path {simd})", env!("CARGO_PKG_VERSION"), hardsoft_series::provenance::GIT_COMMIT);
    Box::leak(v.into_boxed_str())
}

/// SIGINT and SIGTERM ask the running tasks to write their checkpoint and
/// stop (exit status 128 + the signal); a second signal ends the process
/// at once, its folder locks released.
fn catch_signals() -> anyhow::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]).context("cannot catch signals")?;
    std::thread::spawn(move || {
        for signal in signals.forever() {
            if hardsoft_runner::checkpoint::stop_signal().is_some() {
                hardsoft_series::lock::release_all();
                std::process::exit(128 + signal);
            }
            hardsoft_runner::checkpoint::request_stop_by_signal(signal);
        }
    });
    Ok(())
}

/// Whether the command runs simulations (and so stops on a signal after a
/// checkpoint); `bench` and `scenes` keep the default handling.
fn stops_on_signal(c: &Command) -> bool {
    !matches!(c, Command::Bench(_) | Command::Scenes { .. } | Command::Slurm(_))
}

/// The `--quiet` of the command, if it has one.
fn quiet(c: &Command) -> bool {
    match c {
        Command::Run { quiet, .. }
        | Command::Export { quiet, .. }
        | Command::Validate { quiet, .. }
        | Command::Calibrate { quiet, .. }
        | Command::Report { quiet, .. }
        | Command::Init { quiet, .. }
        | Command::Reference { action: ReferenceAction::Record { quiet, .. } }
        | Command::Reference { action: ReferenceAction::Compare { quiet, .. } } => *quiet,
        Command::Scenes { .. } | Command::Bench(_) | Command::Merge { .. } | Command::Import(_) | Command::Slurm(_) => {
            false
        }
    }
}

/// `Ok(false)`: ran, but a gate or check failed.
fn real_main() -> anyhow::Result<bool> {
    let matches = Cli::command().version(long_version()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    // A path the CPU lacks is refused before anything is written.
    hardsoft_core::SimdPath::chosen()?;
    if !(cli.progress_every > 0.0 && cli.progress_every.is_finite()) {
        return Err(hardsoft_series::refuse(format_args!(
            "--progress-every {}: must be a positive number of seconds",
            cli.progress_every
        )));
    }
    // Progress lines only where no bars are drawn: off a terminal.
    let lines = !quiet(&cli.command) && !std::io::stderr().is_terminal();
    hardsoft_runner::progress::print_lines_every(lines.then(|| Duration::from_secs_f64(cli.progress_every)));
    if stops_on_signal(&cli.command) {
        catch_signals()?;
    }
    match cli.command {
        Command::Run { scene, resume, out, state, frame, force, quiet, rerun_references, shard, sets } => {
            let opts = run::RunOptions {
                state,
                frame,
                force,
                progress: !quiet,
                rerun_references,
                shard,
                ..run::RunOptions::new("")
            };
            run_command(scene, resume, out, opts, &sets.set)
        }
        Command::Merge { out, shards } => {
            let result = hardsoft_runner::merge::merge(&out, &shards)?;
            println!("{}", run::describe(&result));
            println!("merged {} shards", shards.len());
            Ok(true)
        }
        Command::Reference { action: ReferenceAction::Record { scene, code, data, quiet } } => {
            let (name, s) = scenes::load(&scene)?;
            for c in codes(code) {
                let dir = recorded::record(&name, &s, c, &data, !quiet)?;
                println!("recorded {} for {name} in {}", c.display_name(), dir.display());
            }
            Ok(true)
        }
        Command::Reference { action: ReferenceAction::Compare { scene, code, data, out, quiet } } => {
            reference_compare(scene, code, data, out, quiet)
        }
        Command::Scenes { print: Some(name) } => {
            print!("{}", scenes::builtin_text(&name)?);
            Ok(true)
        }
        Command::Scenes { print: None } => {
            for (name, _) in scenes::BUILTIN {
                let (_, s) = scenes::load(name)?;
                println!("{name:<14} {}", s.description.as_deref().unwrap_or(""));
            }
            let (map, members) = calibrate::MAP;
            println!("{map:<14} (hardsoft calibrate only) the map of alpha: {}", members.join(", "));
            for (name, parts) in report::COMPOSITES {
                println!("{name:<14} (hardsoft report only) the report of {}", parts.join(" and "));
            }
            Ok(true)
        }
        Command::Import(args) => import_command(args),
        Command::Slurm(args) => slurm_command(args),
        Command::Export { code, scene, out, state, quiet, sets } => {
            let (name, scene) = scenes::load_with(&scene, &sets.set)?;
            let _lock = hardsoft_series::FolderLock::take(&out)?;
            let deck = hardsoft_runner::reference::export(code.name(), &name, &scene, &out, state.as_deref(), !quiet)?;
            println!("{deck}");
            Ok(true)
        }
        Command::Validate { suite, out, junit, quiet: _, list } => {
            let (s, name) = match suite {
                SuiteChoice::Ci => (gates::Suite::Ci, "ci"),
                SuiteChoice::Full => (gates::Suite::Full, "full"),
                SuiteChoice::Stress => (gates::Suite::Stress, "stress"),
            };
            if list {
                print!("{}", gates::list(s));
                return Ok(true);
            }
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("validate-{name}")));
            // Each gate as it finishes (a suite takes minutes).
            let v = gates::validate_with(s, &out, gates::Faults::default(), None, &mut |g| {
                print!("{}", gates::line(g));
                let _ = std::io::stdout().flush();
            })?;
            let passed = gates::write_reports(&v, &out, junit.as_deref())?;
            print!("{}", gates::totals(&v.results));
            Ok(passed)
        }
        Command::Bench(args) => bench_command(args),
        Command::Calibrate { scene, out, force, quiet, shard, strict, sets } => {
            calibrate_command(&scene, out, force, !quiet, shard, strict, &sets.set)
        }
        Command::Report {
            scene,
            out,
            quick,
            rerun_references,
            work_precision,
            no_work_precision,
            single_file,
            strict,
            quiet,
            shard,
            sets,
        } => {
            let work_precision = if no_work_precision { Some(false) } else { work_precision };
            let opts = report::ReportOptions {
                out,
                quick,
                rerun_references,
                work_precision,
                progress: !quiet,
                sets: sets.set,
                single_file,
            };
            if let Some(shard) = shard {
                println!("{}", report::report_share(&scene, &opts, shard)?);
                return Ok(true);
            }
            let r = report::report(&scene, &opts)?;
            println!(
                "report written to {} and {} in {:.0} s; checks: {} passed, {} failed",
                r.html.display(),
                r.markdown.display(),
                r.wall_s,
                r.checks_passed,
                r.checks_failed
            );
            Ok(!strict || r.checks_failed == 0)
        }
        Command::Init { scene, out, from, frame, quiet } => {
            let (_, scene) = scenes::load(&scene)?;
            let source = from.map(|path| hardsoft_runner::state::StateSource { path, frame });
            let text = hardsoft_runner::state::initial_state_text_from(&scene, source.as_ref(), !quiet)?;
            hardsoft_series::write_atomic(&out, text.as_bytes())
                .with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {} ({} particles, {}D)", out.display(), scene.particles, scene.dim);
            Ok(true)
        }
    }
}

/// `hardsoft run`: a scene into a folder, or the resumption of one.
#[allow(clippy::too_many_arguments)]
fn run_command(
    scene: Option<String>,
    resume: Option<PathBuf>,
    out: Option<PathBuf>,
    opts: run::RunOptions,
    sets: &[String],
) -> anyhow::Result<bool> {
    let result = match (resume, scene) {
        (Some(dir), _) => {
            if !sets.is_empty() {
                return Err(hardsoft_series::refuse("--set cannot change the scene of a run to resume"));
            }
            run::resume(&dir, opts.progress)?
        }
        (None, Some(scene)) => {
            let (name, scene) = scenes::load_with(&scene, sets)?;
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&name));
            run::run(&name, &scene, &run::RunOptions { out, ..opts })?
        }
        (None, None) => return Err(hardsoft_series::refuse("give a SCENE, or --resume DIR")),
    };
    println!("{}", run::describe(&result));
    Ok(true)
}

/// `hardsoft reference compare`: run the codes afresh and print how far
/// they are from their recordings.
fn reference_compare(
    scene: String,
    code: CodeChoice,
    data: Option<PathBuf>,
    out: Option<PathBuf>,
    quiet: bool,
) -> anyhow::Result<bool> {
    use hardsoft_reference::recorded::Recording;
    use recorded::compare;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("reference-compare-{scene}")));
    for c in codes(code) {
        let rec = match &data {
            Some(d) => Recording::from_dir(d, &scene, c)?,
            None => Recording::embedded(&scene, c)
                .with_context(|| format!("no recording of {} for scene `{scene}` in this binary", c.display_name()))?,
        };
        let cmp = compare(&rec, &out.join(c.name()), !quiet)?;
        println!(
            "{} {scene}: recorded with {}, now {}; largest |E_now - E_recorded| / E_recorded = {:e} over {} runs",
            c.display_name(),
            cmp.recorded_version,
            cmp.fresh_version,
            cmp.max_rel_energy(),
            cmp.runs.len()
        );
        for r in &cmp.runs {
            println!("  {:<40} {:e} ({} rows)", r.file, r.max_rel_energy, r.rows);
        }
    }
    Ok(true)
}

/// `hardsoft import`: a reference code's log back into a run folder.
fn import_command(args: ImportArgs) -> anyhow::Result<bool> {
    use hardsoft_runner::import::{import, Target};
    let code: hardsoft_reference::ReferenceCode = args.code.parse().context("hardsoft import CODE")?;
    let scene = args.scene.as_deref().map(scenes::load).transpose()?;
    let target = match (args.out, args.into) {
        (Some(out), None) => Target::Out(out),
        (None, Some(into)) => Target::Into(into),
        _ => return Err(hardsoft_series::refuse("give one of --out RUN_DIR or --into RUN_DIR")),
    };
    // Its checks refuse a log that does not fit before anything is written.
    let r = import(code, &args.log, scene, &target).map_err(hardsoft_series::bad_input)?;
    println!(
        "imported {} ({}, {} MPI ranks, {} rows) into {}",
        r.csv.display(),
        r.version,
        r.ranks,
        r.rows,
        r.dir.display()
    );
    Ok(true)
}

/// `hardsoft slurm`: the job-array scripts, and their submission.
fn slurm_command(args: SlurmArgs) -> anyhow::Result<bool> {
    use hardsoft::commands::slurm;
    let hardsoft = match args.hardsoft {
        Some(p) => std::fs::canonicalize(&p).with_context(|| format!("--hardsoft {}", p.display()))?,
        None => std::env::current_exe().context("the path of this hardsoft binary")?,
    };
    let opts = slurm::SlurmOptions {
        shards: args.shards,
        partition: args.partition,
        time: args.time,
        cpus: args.cpus,
        hardsoft,
        max_requeues: args.max_requeues,
        sets: args.sets.set,
        quick: args.quick,
    };
    let kind = match (args.report, args.calibrate) {
        (true, _) => slurm::Kind::Report,
        (_, true) => slurm::Kind::Calibrate,
        _ => slurm::Kind::Run,
    };
    let (job, scripts) =
        slurm::prepare(&args.scene, args.out.as_deref(), kind, &opts).map_err(hardsoft_series::bad_input)?;
    println!(
        "wrote {}, {} and {} ({} shards of {} tasks); submit with: bash {}",
        scripts.shards.display(),
        scripts.merge.display(),
        scripts.submit.display(),
        opts.shards,
        scripts.tasks,
        scripts.submit.display()
    );
    if args.submit {
        let (array, merge, _) = slurm::submit(&scripts)?;
        let into = if job.share.is_some() { job.out.clone() } else { job.out.join("merged") };
        println!("submitted: shards job array {array}, merge job {merge} (into {})", into.display());
    }
    Ok(true)
}

/// `hardsoft bench`: time one engine (and optionally a reference code).
/// `hardsoft calibrate`: a shard, the map, or one calibration.
fn calibrate_command(
    spec: &str,
    out: Option<PathBuf>,
    force: bool,
    progress: bool,
    shard: Option<hardsoft_runner::shard::Shard>,
    strict: bool,
    sets: &[String],
) -> anyhow::Result<bool> {
    if let Some(shard) = shard {
        println!("{}", calibrate::calibrate_share(spec, sets, out.as_deref(), shard, progress)?);
        return Ok(true);
    }
    if calibrate::is_map(spec) {
        let out = out.unwrap_or_else(|| calibrate::default_out(spec));
        print!("{}", calibrate::calibrate_map(sets, &out, progress)?);
        return Ok(true);
    }
    let (name, scene) = scenes::load_with(spec, sets)?;
    let out = out.unwrap_or_else(|| calibrate::default_out(&name));
    let done = calibrate::calibrate(&name, &scene, &out, force, progress)?;
    print!("{}", calibrate::describe(&done.points, &done.skipped));
    println!("wrote {}", out.join("calibration.csv").display());
    let fitted = done.points.iter().all(|p| !p.fit.at_grid_edge && p.fit.alpha.is_finite());
    Ok(!strict || (fitted && done.skipped.is_empty()))
}

fn bench_command(args: BenchArgs) -> anyhow::Result<bool> {
    let vs = args.vs.map(|c| match c {
        Code::Lammps => hardsoft_reference::ReferenceCode::Lammps,
        Code::Liggghts => hardsoft_reference::ReferenceCode::Liggghts,
    });
    let o = bench::BenchOptions {
        engine: match args.engine {
            BenchEngineChoice::Ed => bench::BenchEngine::Ed,
            BenchEngineChoice::Md => bench::BenchEngine::Md,
        },
        setup: bench::BenchSetup {
            dim: args.dim,
            n: args.n,
            nu: args.nu,
            restitution: args.restitution,
            seed: args.seed,
            threads: args.threads,
            repeats: args.repeats,
        },
        tau_c0: args.tau_c0,
        collisions: args.collisions,
        tau: args.tau,
        steps: args.steps,
        steps_per_contact: args.steps_per_contact,
        thermalize: args.thermalize,
        vs,
        work: args.work,
    };
    let v = bench::bench(&o)?;
    if args.json {
        println!("{v}");
    } else {
        println!("{}", bench::describe(&v));
    }
    Ok(true)
}
