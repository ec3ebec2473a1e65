//! LAMMPS and LIGGGHTS as reference engines (docs/physics.md, "Reference
//! codes"): export a scene's initial state and contact law as a data file
//! and an input deck, run the code, and read its thermo output back into the
//! columns of `md.csv`.
//!
//! - [`export`] writes `data.hardsoft` (the state, 17 significant digits, the
//!   density chosen per code so that its mass convention gives `m` exactly)
//!   and `in.hardsoft` (the force law of [`hardsoft_md::ContactLaw`], the step
//!   of [`hardsoft_core::Scene::md_config`], output at the scene's sampling
//!   grid). The deck runs by hand: `lmp -in in.hardsoft` in that folder.
//! - [`run`] exports, starts the code (through `mpirun -np P` for
//!   `mpi_ranks > 1`), parses its log ([`log::parse_log`]) and returns a
//!   [`Table`] with the columns of `md.csv`, the code's version and the exact
//!   command line.
//!
//! Output schedule. The deck has a single `run` command and prints thermo
//! output at exactly the steps of the sampling grid through an equal-style
//! variable (`thermo v_hsNext`). One `run` per grid interval would be wrong:
//! the setup of every `run` recomputes the forces from the full-step
//! velocities, whereas within a run (and in `MdEngine`) the force of a step is
//! evaluated with the half-step velocities; measured here, a second `run`
//! after 357 of 1000 steps changed the kinetic energy at the end by 2e-5
//! relative (216 spheres, `t_c = 0.05`, `dt = t_c/50`), far above round-off.

pub mod code;
pub mod data;
pub mod lammps;
pub mod liggghts;
pub mod log;
pub mod overlaps;
pub mod recorded;
pub mod scenes;
pub mod stamp;

use anyhow::{bail, Context};
pub use code::Code;
use hardsoft_core::{Scene, State};
use hardsoft_md::ContactLaw;
use hardsoft_series::provenance::{FreshProvenance, ReferenceProvenance};
use hardsoft_series::summary::EngineSummary;
use hardsoft_series::{num, write_atomic, Cell, Table};
use hardsoft_series::{sampling_grid, Grid, BASE_COLUMNS};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// Input deck written by [`export`].
pub const INPUT_FILE: &str = "in.hardsoft";
/// Data file written by [`export`] and read by the deck.
pub const DATA_FILE: &str = "data.hardsoft";
/// The open contacts at the output steps, dumped by the deck
/// ([`overlaps`]): what `E_total` is computed from.
pub const OVERLAPS_FILE: &str = "overlaps.dump";
/// The code's standard output and error during [`run`].
pub const SCREEN_FILE: &str = "screen.txt";

/// `t` within this fraction of a step of a step boundary counts as that
/// boundary: our MD's slack, so that the codes sample at the same steps.
pub use hardsoft_md::TIME_SLACK;

/// Largest number of distinct output steps a deck may ask for. The
/// schedule variable is a sum with one term per output step, evaluated at
/// every output, so its cost grows with the square of this number (measured
/// with LAMMPS here: 750 outputs add 0.4 s to a run, 5000 add 17 s).
pub const MAX_OUTPUT_STEPS: usize = 5000;

/// Verlet skin of the codes' neighbour lists, in units of σ (LAMMPS' lj
/// default). It only changes speed, never the trajectory: the lists are
/// checked every step (`neigh_modify delay 0 every 1 check yes`).
pub const SKIN: f64 = 0.3;

/// Columns of the reference time series: those of `md.csv` up to
/// `max_overlap`, in its order, then the step and `E_total`. `fc`,
/// `collisions_per_particle`, `collisions` and `max_overlap` stay empty: the
/// codes do not count contacts begun. The codes' `pe` is zero for granular
/// pair styles, so `E_total = (K + U)/K(0)` takes `U` from the overlaps the
/// deck dumps ([`overlaps`]); recordings made before it have no `E_total`.
pub const COLUMNS: [&str; 13] = [
    BASE_COLUMNS[0],
    BASE_COLUMNS[1],
    BASE_COLUMNS[2],
    BASE_COLUMNS[3],
    BASE_COLUMNS[4],
    "kinetic_energy",
    "collisions",
    "momentum_per_particle",
    "contacts_per_particle",
    "multi_contact_fraction",
    "max_overlap",
    "step",
    "E_total",
];

/// A reference code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ReferenceCode {
    Lammps,
    Liggghts,
}

impl ReferenceCode {
    /// Every reference code, in the order `--code all` runs them.
    pub const ALL: [ReferenceCode; 2] = [ReferenceCode::Lammps, ReferenceCode::Liggghts];

    /// The code's specifics: the one place a reference code is matched on.
    pub fn code(self) -> &'static dyn Code {
        match self {
            ReferenceCode::Lammps => &lammps::Lammps,
            ReferenceCode::Liggghts => &liggghts::Liggghts,
        }
    }
    /// The engine name of the scene (`lammps`, `liggghts`), also the stem of
    /// the CSV file (`lammps.csv`).
    pub fn name(self) -> &'static str {
        self.code().names().name
    }
    /// How people write it.
    pub fn display_name(self) -> &'static str {
        self.code().names().display_name
    }
    /// The binary of the Debian package.
    pub fn default_binary(self) -> &'static str {
        self.code().names().default_binary
    }
    /// The Debian package that provides the binary.
    pub fn debian_package(self) -> &'static str {
        self.code().names().debian_package
    }
    /// The log file the run writes (`-log`).
    pub fn log_file(self) -> &'static str {
        self.code().names().log_file
    }
    /// `lammps.csv` / `liggghts.csv`.
    pub fn csv_file(self) -> String {
        format!("{}.csv", self.name())
    }
    /// The scene's engine of this code.
    pub fn engine(self) -> hardsoft_core::scene::EngineKind {
        self.code().engine()
    }
    pub fn from_engine(kind: hardsoft_core::scene::EngineKind) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.engine() == kind)
    }
}

impl std::str::FromStr for ReferenceCode {
    type Err = anyhow::Error;
    /// `lammps` or `liggghts`.
    fn from_str(s: &str) -> anyhow::Result<Self> {
        Self::ALL.into_iter().find(|c| c.name() == s).with_context(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|c| c.name()).collect();
            format!("`{s}` is not a reference code: use {}", names.join(" or "))
        })
    }
}

/// LAMMPS pair style (ignored for LIGGGHTS, which has one).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PairStyle {
    /// `pair_style gran/hooke k 0 γ/m_red 0 0.0 0`.
    #[default]
    GranHooke,
    /// `pair_style granular` with `hooke k γ/m_red … damping mass_velocity`.
    Granular,
}

impl PairStyle {
    /// The scene value: `gran/hooke` or `granular`.
    pub fn name(self) -> &'static str {
        match self {
            PairStyle::GranHooke => "gran/hooke",
            PairStyle::Granular => "granular",
        }
    }
}

impl std::str::FromStr for PairStyle {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Self> {
        match s {
            "gran/hooke" => Ok(PairStyle::GranHooke),
            "granular" => Ok(PairStyle::Granular),
            _ => bail!(
                "[lammps] pair_style = \"{s}\" is not supported: use \"gran/hooke\" (default) or \"granular\" \
                 (run with hooke stiffness and damping mass_velocity, the same force law)"
            ),
        }
    }
}

/// How to export and start a reference code; `Default` is the Debian
/// binary on `PATH`, one process, `gran/hooke`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReferenceOptions {
    /// The code's binary (a path, or a name looked up in `PATH`); default
    /// `lmp` / `liggghts`.
    pub binary: Option<PathBuf>,
    /// MPI processes; more than 1 runs through `mpirun -np P` (0 counts as 1).
    pub mpi_ranks: usize,
    /// LAMMPS pair style (LIGGGHTS ignores it).
    pub pair_style: PairStyle,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        Self { binary: None, mpi_ranks: 1, pair_style: PairStyle::GranHooke }
    }
}

/// The numbers a deck is made of, each exactly as written into it (shortest
/// text that reads back to the same `f64`).
#[derive(Clone, Debug, PartialEq)]
pub struct DeckParameters {
    pub dim: usize,
    pub particles: usize,
    pub box_length: f64,
    pub diameter: f64,
    pub mass: f64,
    /// Density in the data file: `m / (4π/3 a³)` for LAMMPS (2D too),
    /// `m / (π a²)` for LIGGGHTS in 2D, adjusted by an ulp or two so that the
    /// code's own product gives `m` exactly.
    pub density: f64,
    pub contact_time: f64,
    pub restitution: f64,
    /// `k = m_red (π² + ln² r)/t_c²` ([`ContactLaw::stiffness`]).
    pub stiffness: f64,
    /// `γ = −2 m_red ln r / t_c` ([`ContactLaw::damping`]).
    pub damping: f64,
    /// `γ/m_red`, the codes' `gamman` ([`ContactLaw::damping_per_reduced_mass`]).
    pub damping_per_reduced_mass: f64,
    pub reduced_mass: f64,
    pub dt: f64,
    pub clamp: bool,
    pub skin: f64,
    /// Steps of the whole run.
    pub steps: u64,
    /// Simulated time of step 0 (the state's time).
    pub time0: f64,
}

/// What [`export`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportedDeck {
    pub code: ReferenceCode,
    pub pair_style: Option<PairStyle>,
    pub dir: PathBuf,
    /// `dir/in.hardsoft`.
    pub input: PathBuf,
    /// `dir/data.hardsoft`.
    pub data: PathBuf,
    pub parameters: DeckParameters,
    /// Sampling-grid times of the scene (`run::sampling_grid`).
    pub grid: Vec<f64>,
    /// Step of each grid time: the first step boundary at or after it, as
    /// `MdEngine::advance(Target::Time)` finds it.
    pub schedule: Vec<u64>,
    /// The command that runs the deck by hand in `dir`.
    pub command: Vec<String>,
    /// What the deck says of itself for `hardsoft import` ([`stamp`]).
    pub stamp: stamp::Stamp,
}

/// What [`run`] returns.
#[derive(Clone, Debug)]
pub struct ReferenceRun {
    pub deck: ExportedDeck,
    /// One row per grid time, columns [`COLUMNS`].
    pub table: Table,
    /// The first line of the log, e.g. `LAMMPS (29 Sep 2021 - Update 2)`.
    pub version: String,
    /// The exact command line (argv; the binary as resolved).
    pub command: Vec<String>,
    /// Environment variables set for the child process.
    pub env: Vec<(String, String)>,
    /// Working directory of the run (the deck's folder).
    pub cwd: PathBuf,
    pub log: PathBuf,
    /// `WARNING` lines of the log.
    pub warnings: Vec<String>,
    pub wall_s: f64,
    /// The code's own `Loop time of …` (seconds, summed over blocks): the
    /// time stepping alone, without start-up and reading the data file.
    pub loop_s: Option<f64>,
}

impl ReferenceRun {
    /// Version, command line and parameters for `provenance.json`.
    pub fn provenance(&self) -> FreshProvenance {
        FreshProvenance {
            code: self.deck.code.name().to_string(),
            command: shell_line(&self.command),
            command_line: self.command.clone(),
            cwd: self.cwd.display().to_string(),
            data: self.deck.data.display().to_string(),
            env: self.env.iter().map(|(k, v)| format!("{k}={v}")).collect(),
            input: self.deck.input.display().to_string(),
            log: self.log.display().to_string(),
            loop_s: self.loop_s,
            pair_style: self.deck.pair_style.map(|s| s.name().to_string()),
            parameters: parameters_json(&self.deck.parameters),
            version: self.version.clone(),
            wall_s: self.wall_s,
            warnings: self.warnings.clone(),
        }
    }

    /// The engine's entry of `summary.json`, with its provenance.
    pub fn summary(&self) -> EngineSummary {
        let p = &self.deck.parameters;
        let extra = json!({
            "version": self.version,
            "pair_style": self.deck.pair_style.map(|s| s.name()),
            "contact_time": p.contact_time,
            "k": p.stiffness,
            "gamma": p.damping,
            "gamma_per_reduced_mass": p.damping_per_reduced_mass,
            "dt": p.dt,
            "steps": p.steps,
            "clamp": p.clamp,
            "density": p.density,
            "atom_steps_per_s": p.steps as f64 * p.particles as f64 / self.wall_s,
        });
        EngineSummary {
            provenance: Some(ReferenceProvenance::Fresh(self.provenance())),
            wall_s: Some(self.wall_s),
            ..EngineSummary::new(&self.table, extra)
        }
    }
}

fn parameters_json(p: &DeckParameters) -> Value {
    json!({
        "dim": p.dim, "particles": p.particles, "box_length": p.box_length, "diameter": p.diameter,
        "mass": p.mass, "density": p.density, "contact_time": p.contact_time, "restitution": p.restitution,
        "k": p.stiffness, "gamma": p.damping, "gamma_per_reduced_mass": p.damping_per_reduced_mass,
        "reduced_mass": p.reduced_mass, "dt": p.dt, "clamp": p.clamp, "skin": p.skin, "steps": p.steps,
        "time0": p.time0,
    })
}

/// The binary is not installed (or not where the options say).
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    #[error(
        "{code} binary `{binary}` not found{where_}: install the Debian package with `apt-get install {package}`, \
         or give the binary's path as [{name}] binary"
    )]
    MissingBinary { code: &'static str, name: &'static str, binary: String, where_: String, package: &'static str },
    #[error(
        "`mpirun` not found in PATH, needed for [{name}] mpi_ranks = {ranks}: install it with \
         `apt-get install openmpi-bin`, or set mpi_ranks = 1"
    )]
    MissingMpirun { name: &'static str, ranks: usize },
}

/// The binary [`run`] would start: the option's path, or the name looked up
/// in `PATH`. The error names the Debian package.
pub fn locate_binary(code: ReferenceCode, options: &ReferenceOptions) -> Result<PathBuf, ReferenceError> {
    let wanted = options.binary.clone().unwrap_or_else(|| PathBuf::from(code.default_binary()));
    let missing = |where_: String| ReferenceError::MissingBinary {
        code: code.display_name(),
        name: code.name(),
        binary: wanted.display().to_string(),
        where_,
        package: code.debian_package(),
    };
    if wanted.components().count() > 1 || wanted.is_absolute() {
        // Absolute, since the code runs in the deck's folder.
        return match std::fs::canonicalize(&wanted) {
            Ok(p) if is_executable(&p) => Ok(p),
            _ => Err(missing(String::new())),
        };
    }
    find_in_path(&wanted).ok_or_else(|| missing(" in PATH".into()))
}

fn find_in_path(name: &Path) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0).unwrap_or(false)
}

/// The step of each grid time: `ceil((t − t0)/dt − 1e-9)` (at least 0, never
/// below the previous one), exactly as `MdEngine::advance(Target::Time)`.
pub fn output_schedule(grid: &[f64], time0: f64, dt: f64) -> Vec<u64> {
    let mut last = 0u64;
    grid.iter()
        .map(|&t| {
            let n = ((t - time0) / dt - TIME_SLACK).ceil();
            let n = if n > 0.0 { n as u64 } else { 0 };
            last = last.max(n);
            last
        })
        .collect()
}

/// The numbers of the deck: contact law from [`Scene::md_config`] and
/// [`ContactLaw::new`] (with the state's mass), density per code.
pub fn deck_parameters<const D: usize>(
    code: ReferenceCode,
    scene: &Scene,
    state: &State<D>,
) -> anyhow::Result<DeckParameters> {
    if scene.dim != D {
        bail!("the scene is {}D but the state is {D}D", scene.dim);
    }
    if state.len() != scene.particles {
        bail!("the state has {} particles but the scene says particles = {}", state.len(), scene.particles);
    }
    let cfg = scene.md_config()?;
    let law = ContactLaw::new(cfg.contact_time, cfg.restitution, state.mass, cfg.clamp)?;
    if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
        bail!("[md] dt = {}: the step must be positive and finite", cfg.dt);
    }
    if cfg.dt > law.stability_limit() {
        bail!(
            "[md] dt = {:e} = t_c/{:.3} is above the stability limit of velocity Verlet with half-step damping \
             (t_c/{:.3} for one contact at r = {}), which LAMMPS' and LIGGGHTS' fix nve share with our MD",
            cfg.dt,
            law.contact_time() / cfg.dt,
            law.contact_time() / law.stability_limit(),
            law.restitution()
        );
    }
    if state.pbox.length <= 2.0 * state.diameter {
        bail!("box side {} is not above 2σ = {}", state.pbox.length, 2.0 * state.diameter);
    }
    let density = code.code().density_for_mass(D, state.mass, state.diameter)?;
    Ok(DeckParameters {
        dim: D,
        particles: state.len(),
        box_length: state.pbox.length,
        diameter: state.diameter,
        mass: state.mass,
        density,
        contact_time: law.contact_time(),
        restitution: law.restitution(),
        stiffness: law.stiffness(),
        damping: law.damping(),
        damping_per_reduced_mass: law.damping_per_reduced_mass(),
        reduced_mass: law.reduced_mass(),
        dt: cfg.dt,
        clamp: law.clamp(),
        skin: SKIN * state.diameter,
        steps: 0,
        time0: state.time,
    })
}

/// Writes `dir/data.hardsoft` and `dir/in.hardsoft` for `code` (see the
/// module notes); `dir` is created. A collision stop is refused: the codes
/// do not count collisions.
pub fn export<const D: usize>(
    code: ReferenceCode,
    scene: &Scene,
    state: &State<D>,
    dir: &Path,
    options: &ReferenceOptions,
) -> anyhow::Result<ExportedDeck> {
    export_named(code, None, scene, state, dir, options)
}

/// [`export`], with the scene's name in the deck's [`stamp`].
pub fn export_named<const D: usize>(
    code: ReferenceCode,
    scene_name: Option<&str>,
    scene: &Scene,
    state: &State<D>,
    dir: &Path,
    options: &ReferenceOptions,
) -> anyhow::Result<ExportedDeck> {
    let mut p = deck_parameters(code, scene, state)?;
    let grid = match sampling_grid(scene) {
        Grid::Times(ts) => ts,
        Grid::Collisions(_) => bail!(
            "stop.collisions is not supported by the {} reference: {} does not count collisions (contacts \
             begun), so it cannot stop or sample by them; stop the scene by `time` or `tau`",
            code.name(),
            code.display_name()
        ),
    };
    let schedule = output_schedule(&grid, p.time0, p.dt);
    p.steps = schedule.last().copied().unwrap_or(0);
    let distinct = distinct_positive(&schedule);
    if distinct.len() > MAX_OUTPUT_STEPS {
        bail!(
            "the sampling grid asks for output at {} distinct steps; the {} deck supports at most \
             {MAX_OUTPUT_STEPS} (its output schedule is one variable with a term per output step): lower \
             output.samples",
            distinct.len(),
            code.display_name()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let data = dir.join(DATA_FILE);
    let input = dir.join(INPUT_FILE);
    write_atomic(&data, data::data_file(code, state, &p).as_bytes())?;
    let pair_style = code.code().has_pair_styles().then_some(options.pair_style);
    let mut deck = ExportedDeck {
        code,
        pair_style,
        dir: dir.to_path_buf(),
        input,
        data,
        stamp: stamp::Stamp {
            code: code.name().to_string(),
            scene_name: scene_name.map(str::to_string),
            initial_state_sha256: hardsoft_core::state::sha256_hex(state.to_text().as_bytes()),
            time0: state.time,
            diameter: Some(p.diameter),
            stiffness: Some(p.stiffness),
            hardsoft_version: env!("CARGO_PKG_VERSION").to_string(),
            hardsoft_commit: hardsoft_series::provenance::GIT_COMMIT.to_string(),
        },
        parameters: p,
        grid,
        schedule,
        command: Vec::new(),
    };
    deck.command = hand_command(code, options);
    write_atomic(&deck.input, input_deck(scene, &deck).as_bytes())?;
    Ok(deck)
}

fn hand_command(code: ReferenceCode, options: &ReferenceOptions) -> Vec<String> {
    let bin = options.binary.as_ref().map(|b| b.display().to_string()).unwrap_or(code.default_binary().into());
    let mut c = Vec::new();
    if options.mpi_ranks > 1 {
        c.extend(["mpirun".to_string(), "-np".into(), options.mpi_ranks.to_string()]);
    }
    c.extend([bin, "-in".into(), INPUT_FILE.into(), "-log".into(), code.log_file().into(), "-nocite".into()]);
    c
}

fn distinct_positive(schedule: &[u64]) -> Vec<u64> {
    let mut d: Vec<u64> = schedule.iter().copied().filter(|&n| n > 0).collect();
    d.dedup();
    d
}

/// The equal-style formula returning the next output step after `step`:
/// `n1 + (n2 − n1)·(step ≥ n1) + … + 1·(step ≥ nK)`, in lines of eight terms
/// joined by `&`. After the last output it returns `nK + 1` (never reached).
pub fn schedule_formula(outputs: &[u64]) -> String {
    let Some((&first, _)) = outputs.split_first() else { return "1".into() };
    let mut terms = vec![first.to_string()];
    for w in outputs.windows(2) {
        terms.push(format!("{}*(step>={})", w[1] - w[0], w[0]));
    }
    terms.push(format!("1*(step>={})", outputs[outputs.len() - 1]));
    let lines: Vec<String> = terms.chunks(8).map(|c| c.join(" + ")).collect();
    lines.join(" + &\n    ")
}

/// Line `# …` comments, ASCII only (the codes' input readers are byte based).
fn comment(s: &mut String, text: &str) {
    for line in text.lines() {
        let ascii: String = line.trim_end().chars().map(|c| if c.is_ascii() { c } else { '?' }).collect();
        if ascii.is_empty() {
            s.push_str("#\n");
        } else {
            let _ = writeln!(s, "# {ascii}");
        }
    }
}

fn input_deck(scene: &Scene, deck: &ExportedDeck) -> String {
    let p = &deck.parameters;
    let code = deck.code;
    let mut s = String::new();
    let style = match deck.pair_style {
        Some(ps) => format!(", pair_style {}", ps.name()),
        None => ", pair_style gran model hooke/stiffness".into(),
    };
    comment(
        &mut s,
        &format!(
            "hardsoft reference deck for {}{style}, written by hardsoft {} (commit {}).\n\
             Runs by hand in this folder: {}\n\
             The same initial state ({DATA_FILE}) and force law as hardsoft's soft-sphere MD (engines/md),\n\
             see docs/physics.md, \"Reference codes\".",
            code.display_name(),
            env!("CARGO_PKG_VERSION"),
            hardsoft_series::provenance::GIT_COMMIT,
            shell_line(&deck.command),
        ),
    );
    s.push_str("#\n");
    comment(
        &mut s,
        "Read back by `hardsoft import` from the log (the code echoes these lines into it): the run's\n\
         identity, then the hardsoft scene (resolved, defaults filled in).",
    );
    s.push_str(&stamp::stamp_lines(&deck.stamp, scene));
    s.push_str("#\n");
    comment(
        &mut s,
        &format!(
            "Contact law (hardsoft_md::ContactLaw; linear spring-dashpot, frictionless):\n\
             \x20 F_i = (k delta - gamma v_n) n, delta = sigma - |r_ij|, m_red = m/2 = {}\n\
             \x20 t_c = {} (contact duration), r = {} (restitution)\n\
             \x20 k = m_red (pi^2 + ln(r)^2) / t_c^2 = {}\n\
             \x20 gamma = -2 m_red ln(r) / t_c = {};  gamma/m_red = {} (the codes' gamman: damping m_eff gamman v_n)\n\
             \x20 clamp F >= 0: {}\n\
             \x20 dt = {} (t_c/{}), {} steps from t = {} to t = {}",
            num(p.reduced_mass),
            num(p.contact_time),
            num(p.restitution),
            num(p.stiffness),
            num(p.damping),
            num(p.damping_per_reduced_mass),
            if p.clamp { "yes" } else { "no" },
            num(p.dt),
            num(p.contact_time / p.dt),
            p.steps,
            num(p.time0),
            num(p.time0 + p.steps as f64 * p.dt),
        ),
    );
    comment(
        &mut s,
        &format!(
            "Particles: N = {}, sigma = {}, m = {}; density {} in the data file gives m exactly with {}.",
            p.particles,
            num(p.diameter),
            num(p.mass),
            num(p.density),
            code.code().mass_convention(p.dim)
        ),
    );
    s.push('\n');
    let (atom_style, comm) = (code.code().names().atom_style, code.code().names().comm_line);
    let _ = writeln!(s, "units           lj");
    let _ = writeln!(s, "dimension       {}", p.dim);
    let _ = writeln!(s, "boundary        p p p");
    let _ = writeln!(s, "atom_style      {atom_style}");
    let _ = writeln!(s, "newton          off");
    let _ = writeln!(s, "{comm}");
    let _ = writeln!(s, "read_data       {DATA_FILE}");
    s.push('\n');
    code.code().pair_lines(&mut s, deck.pair_style.unwrap_or_default(), p);
    s.push('\n');
    let _ = writeln!(s, "# neighbour lists: skin {} sigma, checked every step (speed only, not the trajectory)", SKIN);
    let _ = writeln!(s, "neighbor        {} bin", num(p.skin));
    let _ = writeln!(s, "neigh_modify    delay 0 every 1 check yes");
    let _ = writeln!(s, "timestep        {}", num(p.dt));
    let _ =
        writeln!(s, "# velocity Verlet; the pair force of a step sees the half-step velocities, as in hardsoft's MD");
    let _ = writeln!(s, "fix             hsNVE all nve");
    if p.dim == 2 {
        let _ = writeln!(s, "fix             hs2D all enforce2d");
    }
    s.push('\n');
    comment(
        &mut s,
        "Output: kinetic energy sum m v^2/2 (compute ke, not the temperature, whose D N - D degrees of\n\
         freedom would need converting), contacts (sum over particles of their contacts = 2 x pairs),\n\
         particles in two or more contacts, total momentum.",
    );
    let _ = writeln!(s, "compute         hsKE all ke");
    let _ = writeln!(s, "compute         hsCount all contact/atom");
    let _ = writeln!(s, "compute         hsCont all reduce sum c_hsCount");
    let _ = writeln!(s, "variable        hsMultiAtom atom c_hsCount>=2");
    let _ = writeln!(s, "compute         hsMulti all reduce sum v_hsMultiAtom");
    let axes = if p.dim == 2 { &["x", "y"][..] } else { &["x", "y", "z"][..] };
    let mut momentum = String::new();
    for a in axes {
        let _ = writeln!(s, "variable        hsP{a} equal vcm(all,{a})*mass(all)");
        let _ = write!(momentum, " v_hsP{a}");
    }
    s.push('\n');
    let outputs = distinct_positive(&deck.schedule);
    comment(
        &mut s,
        "Output schedule: the scene's sampling grid (hardsoft run::sampling_grid), each time mapped to the\n\
         first step boundary at or after it (slack 1e-9 dt), as hardsoft's MdEngine::advance does.\n\
         One single run: thermo output comes at exactly these steps through the variable hsNext (the\n\
         next output step). A run per interval would differ: each run's setup recomputes the forces\n\
         from full-step velocities.\n\
         \x20 sample  t_grid  step",
    );
    let rows: String = deck
        .grid
        .iter()
        .zip(&deck.schedule)
        .enumerate()
        .map(|(k, (t, n))| format!("  {k:6}  {}  {n}\n", num(*t)))
        .collect();
    comment(&mut s, &rows);
    if outputs.is_empty() {
        let _ = writeln!(s, "thermo          0");
    } else {
        let _ = writeln!(s, "variable        hsNext equal \"{}\"", schedule_formula(&outputs));
        let _ = writeln!(s, "thermo          v_hsNext");
    }
    let _ = writeln!(s, "thermo_style    custom step c_hsKE c_hsCont c_hsMulti{momentum}");
    let _ = writeln!(s, "thermo_modify   norm no format float %.17g flush yes");
    s.push('\n');
    overlap_dump_lines(&mut s, code, p.steps, outputs.is_empty());
    let _ = writeln!(s, "run             {}", p.steps);
    s
}

/// The dump of the open contacts at the output steps ([`OVERLAPS_FILE`]):
/// at the thermo steps of `v_hsNext`, or without a schedule (`thermo 0`) at
/// the first and the last step.
fn overlap_dump_lines(s: &mut String, code: ReferenceCode, steps: u64, no_schedule: bool) {
    let ov = code.code().overlap_dump();
    comment(
        s,
        &format!(
            "The open contacts at the same steps, one {} per contact, for the elastic energy U = k/2 sum delta^2\n\
             (the codes' pe is zero for granular pair styles; hardsoft adds U to K for E_total).",
            match ov.value {
                code::OverlapValue::Distance => "centre distance |r_ij| (delta = sigma - |r_ij|)",
                code::OverlapValue::Overlap => "overlap delta",
            }
        ),
    );
    let every = if no_schedule { format!("{}", steps.max(1)) } else { "1".into() };
    let _ = writeln!(s, "compute         hsOv all {}", ov.compute);
    let _ = writeln!(s, "dump            hsOv all local {every} {OVERLAPS_FILE} {}", ov.column);
    let every_var = if no_schedule { "" } else { " every v_hsNext" };
    let _ = writeln!(s, "dump_modify     hsOv{every_var} first yes {}", ov.format);
    s.push('\n');
}

/// A command line as one shell-quoted string (for people, not for `sh`).
pub fn shell_line(argv: &[String]) -> String {
    argv.iter()
        .map(|a| {
            if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:+,".contains(c)) {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Exports (see [`export`]) into `dir`, runs the code there, and reads its
/// log into a table with one row per grid time.
pub fn run<const D: usize>(
    code: ReferenceCode,
    scene: &Scene,
    state: &State<D>,
    dir: &Path,
    options: &ReferenceOptions,
) -> anyhow::Result<ReferenceRun> {
    let binary = locate_binary(code, options)?;
    let ranks = options.mpi_ranks.max(1);
    let mpirun = if ranks > 1 {
        Some(find_in_path(Path::new("mpirun")).ok_or(ReferenceError::MissingMpirun { name: code.name(), ranks })?)
    } else {
        None
    };
    let deck = export(code, scene, state, dir, options)?;
    let log = dir.join(code.log_file());
    let _ = std::fs::remove_file(&log);
    let mut argv: Vec<String> = Vec::new();
    if let Some(m) = &mpirun {
        argv.extend([m.display().to_string(), "-np".into(), ranks.to_string()]);
    }
    argv.extend([
        binary.display().to_string(),
        "-in".into(),
        INPUT_FILE.into(),
        "-log".into(),
        code.log_file().into(),
        "-nocite".into(),
    ]);
    // One OpenMP thread per rank (and no notice about it in the log);
    // OpenMPI refuses to start as root without the two confirmations.
    let mut env = vec![("OMP_NUM_THREADS".to_string(), "1".to_string())];
    if mpirun.is_some() {
        env.push(("OMPI_ALLOW_RUN_AS_ROOT".into(), "1".into()));
        env.push(("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM".into(), "1".into()));
    }
    let screen_path = dir.join(SCREEN_FILE);
    let screen =
        std::fs::File::create(&screen_path).with_context(|| format!("cannot create {}", screen_path.display()))?;
    let mut cmd = Command::new(&argv[0]);
    cmd.args(&argv[1..])
        .current_dir(dir)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(screen.try_clone()?)
        .stderr(screen);
    let started = Instant::now();
    let mut child = cmd.spawn().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            anyhow::Error::new(ReferenceError::MissingBinary {
                code: code.display_name(),
                name: code.name(),
                binary: argv[0].clone(),
                where_: String::new(),
                package: code.debian_package(),
            })
        } else {
            anyhow::Error::new(e).context(format!("cannot start `{}`", shell_line(&argv)))
        }
    })?;
    // Waited for in short sleeps, so that a stop (SIGINT/SIGTERM) ends the
    // code too; a resumed run reruns it from the start.
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if hardsoft_series::interrupt::stop_requested() {
            let _ = child.kill();
            let _ = child.wait();
            return Err(hardsoft_series::interrupt::Interrupted { dir: dir.to_path_buf() }.into());
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let wall_s = started.elapsed().as_secs_f64();
    let log_text = std::fs::read_to_string(&log).unwrap_or_default();
    let parsed = log::parse_log(&log_text);
    let failure = |what: String| -> anyhow::Error {
        let screen_tail = tail(&std::fs::read_to_string(&screen_path).unwrap_or_default(), 12);
        anyhow::anyhow!(
            "{} run `{}` in {} {what}\nlast lines of {SCREEN_FILE}:\n{screen_tail}",
            code.display_name(),
            shell_line(&argv),
            dir.display()
        )
    };
    if !status.success() {
        let why = match &parsed {
            Err(e) => e.to_string(),
            Ok(_) => format!("exited with {status}"),
        };
        return Err(failure(format!("failed ({status}): {why}")));
    }
    let parsed = parsed.map_err(|e| failure(format!("left a log {} that cannot be read: {e}", log.display())))?;
    let overlaps = overlaps::Overlaps::read(&dir.join(OVERLAPS_FILE))
        .map_err(|e| failure(format!("left no readable {OVERLAPS_FILE}: {e:#}")))?;
    let table = table_from_log(scene, &deck, &parsed, &overlaps)
        .map_err(|e| failure(format!("left a log {} without the expected output: {e:#}", log.display())))?;
    Ok(ReferenceRun {
        version: parsed.version.clone().unwrap_or_else(|| "unknown".into()),
        deck,
        table,
        command: argv,
        env,
        cwd: dir.to_path_buf(),
        log,
        warnings: parsed.warnings.clone(),
        wall_s,
        loop_s: parsed.blocks.iter().map(|b| log::loop_seconds(&b.loop_line)).sum(),
    })
}

fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// One row per grid time from the thermo output of the deck's schedule and
/// the open contacts it dumped.
pub fn table_from_log(
    scene: &Scene,
    deck: &ExportedDeck,
    parsed: &log::ThermoLog,
    overlaps: &overlaps::Overlaps,
) -> anyhow::Result<Table> {
    let p = &deck.parameters;
    let elastic = overlaps::Elastic {
        overlaps,
        value: deck.code.code().overlap_dump().value,
        diameter: p.diameter,
        stiffness: p.stiffness,
    };
    let at = OutputSteps {
        particles: p.particles,
        dim: p.dim,
        time0: p.time0,
        dt: p.dt,
        schedule: &deck.schedule,
        elastic: Some(elastic),
    };
    table_from_thermo(scene, &at, parsed)
}

/// What turns thermo rows into the series: the steps of the sampling grid
/// and the numbers that convert them.
pub struct OutputSteps<'a> {
    pub particles: usize,
    pub dim: usize,
    /// Simulated time of step 0.
    pub time0: f64,
    pub dt: f64,
    /// Step of each grid time ([`output_schedule`]).
    pub schedule: &'a [u64],
    /// The open contacts, for `E_total` (left empty without them: a log of
    /// a deck from before the dump, imported alone).
    pub elastic: Option<overlaps::Elastic<'a>>,
}

/// [`table_from_log`] from the output steps alone (no deck at hand: a log
/// brought back by `hardsoft import`).
pub fn table_from_thermo(scene: &Scene, p: &OutputSteps, parsed: &log::ThermoLog) -> anyhow::Result<Table> {
    let n = p.particles as f64;
    let rows = parsed.rows_by_step();
    let col = |name: &str| -> anyhow::Result<usize> {
        parsed
            .columns()
            .iter()
            .position(|c| c == name)
            .with_context(|| format!("the thermo output has no column `{name}` (columns {:?})", parsed.columns()))
    };
    let ke_col = col("hsKE")?;
    let contacts_col = col("hsCont")?;
    let multi_col = col("hsMulti")?;
    let axes: &[&str] = if p.dim == 2 { &["hsPx", "hsPy"] } else { &["hsPx", "hsPy", "hsPz"] };
    let p_cols = axes.iter().map(|a| col(a)).collect::<anyhow::Result<Vec<_>>>()?;
    let value = |step: u64| -> anyhow::Result<&Vec<f64>> {
        rows.get(&step).copied().with_context(|| {
            format!(
                "no thermo row for step {step} (the log has {} rows, last step {:?}): the run stopped early",
                rows.len(),
                rows.keys().next_back()
            )
        })
    };
    let k0 = value(0)?[ke_col];
    let mut table = Table::new(&COLUMNS);
    for &step in p.schedule {
        let r = value(step)?;
        let t = p.time0 + step as f64 * p.dt;
        let ke = r[ke_col];
        let momentum = p_cols.iter().map(|&c| r[c] * r[c]).sum::<f64>().sqrt();
        let e_total = match &p.elastic {
            Some(elastic) => {
                let (open, u) = elastic.at(step)?;
                // contact/atom counts each contact at both ends. A pair at
                // contact to round-off (|r − σ| ~ ε L: the shared start is
                // taken at an ED collision, whose pair touches exactly) may
                // be in one count and not the other, as the two computes
                // take r from different periodic images; it holds no energy
                // beyond round-off. A dump that misses or doubles contacts
                // differs by more than that one pair.
                if ((2 * open) as f64 - r[contacts_col]).abs() > 2.0 {
                    bail!(
                        "at step {step} the dump lists {open} open contacts but contact/atom counts {} contact ends \
                         (twice the contacts)",
                        r[contacts_col]
                    );
                }
                Cell::from((ke + u) / k0)
            }
            None => Cell::Missing,
        };
        table.push(vec![
            Cell::from(t),
            Cell::from(scene.scaled_time(t)),
            Cell::from(ke / k0),
            Cell::Missing,
            Cell::Missing,
            Cell::from(ke),
            Cell::Missing,
            Cell::from(momentum / n),
            Cell::from(r[contacts_col] / n),
            Cell::from(r[multi_col] / n),
            Cell::Missing,
            Cell::from(step),
            e_total,
        ]);
    }
    Ok(table)
}
