//! `hardsoft import lammps|liggghts LOG`: the log of a run of an exported
//! deck, made elsewhere (by hand, over MPI on a cluster), brought back as
//! the series an in-process run of the code writes (`lammps.csv`,
//! `liggghts.csv`), into a new run folder or beside the engines of an
//! existing one of the same scene and initial state.
//!
//! The deck's stamp ([`hardsoft_reference::stamp`]) says which scene and
//! initial state it was made from; the log holds it because the codes echo
//! the deck's comments. The series is computed by the same function as an
//! in-process run's ([`hardsoft_reference::table_from_thermo`]), so at the
//! same rank count the file is the same to the byte.

use anyhow::{bail, Context};
use hardsoft_core::Scene;
use hardsoft_reference::overlaps::{Elastic, Overlaps};
use hardsoft_reference::stamp::{self, ReadStamp};
use hardsoft_reference::{log, output_schedule, table_from_thermo, OutputSteps, ReferenceCode};
use hardsoft_series::provenance::{
    ImportedProvenance, InitialState, InitialStates, Machine, Provenance, ProvenanceWall, ReferenceEntry,
    ReferenceProvenance, StateOrigin, GIT_COMMIT,
};
use hardsoft_series::summary::{CaseSummary, EngineSummary, FORMAT_VERSION};
use hardsoft_series::{read_provenance, read_summary, sampling_grid, write_atomic, write_record};
use hardsoft_series::{Grid, Status, Summary, Table};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Where the imported series goes.
#[derive(Clone, Debug)]
pub enum Target {
    /// A new run folder holding only the code's series.
    Out(PathBuf),
    /// An existing finished run folder of the same scene and initial state.
    Into(PathBuf),
}

/// What [`import`] wrote.
#[derive(Clone, Debug)]
pub struct Imported {
    pub dir: PathBuf,
    pub csv: PathBuf,
    pub ranks: usize,
    pub rows: usize,
    pub version: String,
}

/// A log read and checked: the stamp, the thermo output, the rank count.
struct LogRun {
    text: String,
    stamp: ReadStamp,
    thermo: log::ThermoLog,
    ranks: usize,
}

fn read_log(code: ReferenceCode, path: &Path) -> anyhow::Result<LogRun> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read the log {}", path.display()))?;
    let where_ = || format!("the log {}", path.display());
    let stamp = stamp::read_stamp(&text).with_context(where_)?;
    if stamp.stamp.code != code.name() {
        bail!(
            "{} is the log of a {} deck (`# hardsoft: code = \"{}\"`), not {}: use `hardsoft import {}`",
            path.display(),
            stamp.stamp.code,
            stamp.stamp.code,
            code.display_name(),
            stamp.stamp.code
        );
    }
    let thermo = log::parse_log(&text).with_context(where_)?;
    let loops: Vec<&str> = thermo.blocks.iter().map(|b| b.loop_line.as_str()).collect();
    let ranks = stamp::ranks(&loops).with_context(where_)?;
    let particles = stamp.scene.particles;
    if let Some(n) = loops.iter().find_map(|l| stamp::atoms(l)).filter(|&n| n != particles) {
        bail!("{}: the code ran {n} atoms, but the deck's scene has particles = {particles}", where_());
    }
    Ok(LogRun { text, stamp, thermo, ranks })
}

/// Reads the log at `log_path` and writes the code's series into `target`;
/// `scene` (name, scene) is checked against the deck's when given. Every
/// check is made before anything is written.
pub fn import(
    code: ReferenceCode,
    log_path: &Path,
    scene: Option<(String, Scene)>,
    target: &Target,
) -> anyhow::Result<Imported> {
    let run = read_log(code, log_path)?;
    let stamped = &run.stamp;
    if let Some((name, s)) = &scene {
        check_same(code, &stamped.scene, s, &format!("the scene `{name}`"), log_path)?;
        check_name(stamped.stamp.scene_name.as_deref(), name, log_path)?;
    }
    let (dir, scene, name) = match target {
        Target::Into(dir) => {
            let (folder_scene, name) = check_into(code, dir, &run, log_path)?;
            (dir.clone(), folder_scene, name)
        }
        Target::Out(dir) => {
            if dir.join("summary.json").exists() || dir.join("scene.toml").exists() {
                bail!(
                    "{} already holds a run: give a new folder to --out, or add the series to it with --into",
                    dir.display()
                );
            }
            let (name, s) = scene.unwrap_or_else(|| {
                let name = stamped.stamp.scene_name.clone().unwrap_or_else(|| format!("imported-{}", code.name()));
                (name, stamped.scene.clone())
            });
            (dir.clone(), hardsoft_reference::recorded::reduced_scene(&s, code), name)
        }
    };
    // The open contacts the deck dumped, beside the log (a deck from before
    // the dump has none: its `E_total` stays empty).
    let dump = log_path.with_file_name(hardsoft_reference::OVERLAPS_FILE);
    let overlaps = if dump.exists() { Some(Overlaps::read(&dump)?) } else { None };
    let table = series(code, &scene, &run, overlaps.as_ref())?;
    let provenance = ImportedProvenance {
        code: code.name().to_string(),
        deck_written_by_hardsoft: stamped.stamp.hardsoft_commit.clone(),
        imported_with: std::env::args().collect(),
        initial_state_sha256: stamped.stamp.initial_state_sha256.clone(),
        log: std::fs::canonicalize(log_path).unwrap_or_else(|_| log_path.to_path_buf()).display().to_string(),
        log_sha256: hardsoft_core::state::sha256_hex(run.text.as_bytes()),
        loop_s: run.thermo.blocks.iter().map(|b| log::loop_seconds(&b.loop_line)).sum(),
        mpi_ranks: run.ranks,
        scene_name: stamped.stamp.scene_name.clone(),
        source: "imported".to_string(),
        version: run.thermo.version.clone().unwrap_or_else(|| "unknown".into()),
        warnings: run.thermo.warnings.clone(),
    };
    let mut summary = EngineSummary::new(
        &table,
        json!({ "source": "imported", "version": provenance.version, "mpi_ranks": run.ranks }),
    );
    summary.wall_s = provenance.loop_s;
    summary.provenance = Some(ReferenceProvenance::Imported(provenance.clone()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The series and the log first, the records that list them last: an
    // import stopped half-way leaves a folder that does not claim the code.
    let csv = dir.join(code.csv_file());
    table.write(&csv)?;
    write_atomic(&dir.join(code.log_file()), run.text.as_bytes())?;
    if overlaps.is_some() {
        let bytes = std::fs::read(&dump).with_context(|| format!("cannot read {}", dump.display()))?;
        write_atomic(&dir.join(hardsoft_reference::OVERLAPS_FILE), &bytes)?;
    }
    match target {
        Target::Into(_) => add_to_records(&dir, code, summary, provenance)?,
        Target::Out(_) => new_records(&dir, &name, &scene, code, summary, provenance)?,
    }
    Ok(Imported { dir, csv, ranks: run.ranks, rows: table.rows.len(), version: run.thermo.version.unwrap_or_default() })
}

fn check_same(code: ReferenceCode, deck: &Scene, other: &Scene, what: &str, log_path: &Path) -> anyhow::Result<()> {
    if stamp::same_work(deck, other, code) {
        return Ok(());
    }
    bail!(
        "the deck of {} was exported from another scene than {what}: they differ beyond engines, description, \
         limits and the code's binary and rank count (compare the `# hardsoft-scene:` lines of the log with \
         {what}'s scene.toml)",
        log_path.display()
    )
}

fn check_name(stamped: Option<&str>, name: &str, log_path: &Path) -> anyhow::Result<()> {
    match stamped {
        Some(s) if s != name => bail!(
            "the deck of {} was exported from the scene `{s}`, not `{name}`: import it with --scene {s}, or into a \
             run of `{s}`",
            log_path.display()
        ),
        _ => Ok(()),
    }
}

/// `--into DIR`: a finished run, one case and one replica, without the
/// code yet, of the same scene and initial state. Its scene and name.
fn check_into(code: ReferenceCode, dir: &Path, run: &LogRun, log_path: &Path) -> anyhow::Result<(Scene, String)> {
    let summary = read_summary(dir).with_context(|| format!("--into {}: no finished run there", dir.display()))?;
    let text = std::fs::read_to_string(dir.join("scene.toml"))
        .with_context(|| format!("--into {}: no scene.toml", dir.display()))?;
    let scene = Scene::from_toml(&text).with_context(|| format!("{}/scene.toml", dir.display()))?;
    let case = match &summary {
        Summary::Case(c) if c.replicas == 1 => c,
        Summary::Case(c) => bail!(
            "--into {}: the run has replicas = {}; one exported deck is one initial state, so import into a run \
             with replicas = 1",
            dir.display(),
            c.replicas
        ),
        Summary::Sweep(_) => bail!(
            "--into {}: the run is a sweep; one exported deck is one case, so import into a run without sweeps",
            dir.display()
        ),
    };
    if !case.status.is_ok() {
        bail!("--into {}: the run did not finish (summary.json status \"{}\")", dir.display(), case.status);
    }
    if case.engines.contains_key(code.name()) {
        bail!("--into {}: the run already has {} ({})", dir.display(), code.display_name(), code.csv_file());
    }
    check_same(code, &run.stamp.scene, &scene, &format!("the run in {}", dir.display()), log_path)?;
    check_name(run.stamp.stamp.scene_name.as_deref(), &case.scene, log_path)?;
    let sha = &run.stamp.stamp.initial_state_sha256;
    // With `[md] start = "soft-thermalized"` the soft spheres and the codes
    // start from the soft state, whose SHA-256 the MD's entry records.
    let soft = case.engines.values().find_map(|e| e.extra.get("start")?.get("sha256")?.as_str());
    let started = soft.or(case.initial_state_sha256.first().map(String::as_str));
    if started != Some(sha.as_str()) {
        bail!(
            "the deck of {} was made from the initial state with SHA-256 {sha}, but the run in {} started from {}: \
             export the deck with --state {}/initial_state.txt",
            log_path.display(),
            dir.display(),
            started.unwrap_or("none"),
            dir.display()
        );
    }
    Ok((scene, case.scene.clone()))
}

/// The series of the log on the scene's sampling grid.
fn series(code: ReferenceCode, scene: &Scene, run: &LogRun, overlaps: Option<&Overlaps>) -> anyhow::Result<Table> {
    let dt = scene.md_config()?.dt;
    let grid = match sampling_grid(scene) {
        Grid::Times(ts) => ts,
        Grid::Collisions(_) => bail!("stop.collisions: {} does not count collisions", code.display_name()),
    };
    let schedule = output_schedule(&grid, run.stamp.stamp.time0, dt);
    let stamp = &run.stamp.stamp;
    let elastic = match (overlaps, stamp.diameter, stamp.stiffness) {
        (Some(overlaps), Some(diameter), Some(stiffness)) => {
            Some(Elastic { overlaps, value: code.code().overlap_dump().value, diameter, stiffness })
        }
        (Some(_), _, _) => bail!(
            "the deck of the log has no `diameter` and `stiffness` in its `# hardsoft:` lines, so the {} beside \
             it cannot be turned into an energy: export the deck again",
            hardsoft_reference::OVERLAPS_FILE
        ),
        (None, _, _) => None,
    };
    let steps = OutputSteps {
        particles: scene.particles,
        dim: scene.dim,
        time0: stamp.time0,
        dt,
        schedule: &schedule,
        elastic,
    };
    table_from_thermo(scene, &steps, &run.thermo).context("the log does not hold the deck's output")
}

fn add_to_records(
    dir: &Path,
    code: ReferenceCode,
    engine: EngineSummary,
    provenance: ImportedProvenance,
) -> anyhow::Result<()> {
    let mut summary = read_summary(dir)?;
    let Summary::Case(case) = &mut summary else { unreachable!("checked: one case") };
    case.engines.insert(code.name().to_string(), engine);
    if let Ok(mut p) = read_provenance(dir) {
        p.references.push(entry(code, provenance));
        write_record(&dir.join("provenance.json"), &p)?;
    }
    write_record(&dir.join("summary.json"), &summary)
}

fn entry(code: ReferenceCode, provenance: ImportedProvenance) -> ReferenceEntry {
    ReferenceEntry {
        case: String::new(),
        engine: code.name().to_string(),
        provenance: ReferenceProvenance::Imported(provenance),
        replica: 0,
    }
}

/// `--out DIR`: the records of a run folder holding only the code.
fn new_records(
    dir: &Path,
    name: &str,
    scene: &Scene,
    code: ReferenceCode,
    engine: EngineSummary,
    provenance: ImportedProvenance,
) -> anyhow::Result<()> {
    let sha = provenance.initial_state_sha256.clone();
    let log = provenance.log.clone();
    write_atomic(&dir.join("scene.toml"), scene.to_toml().as_bytes())?;
    let p = Provenance {
        command_line: std::env::args().collect(),
        cpu: None,
        format_version: FORMAT_VERSION,
        git_commit: GIT_COMMIT.to_string(),
        initial_state: InitialStates::One(InitialState {
            file: String::new(),
            how: StateOrigin::File { source: format!("the deck of {log}") },
            sha256: sha.clone(),
            wall_s: 0.0,
        }),
        machine: Machine::this(),
        md_start: None,
        merged_from: Vec::new(),
        program: "hardsoft".to_string(),
        references: vec![entry(code, provenance)],
        replica_seeds: vec![scene.replica_seed(0)],
        resumed_with: None,
        scene: name.to_string(),
        seed: scene.seed,
        simd: None,
        threads: 1,
        version: env!("CARGO_PKG_VERSION").to_string(),
        wall_s: ProvenanceWall { initial_states: 0.0, total: 0.0 },
    };
    write_record(&dir.join("provenance.json"), &p)?;
    let mut engines = std::collections::BTreeMap::new();
    engines.insert(code.name().to_string(), engine);
    let summary = Summary::Case(CaseSummary {
        case: String::new(),
        cpu: None,
        dim: scene.dim,
        engines,
        enskog_time0: scene.enskog_time0(),
        format_version: FORMAT_VERSION,
        initial_state_sha256: vec![sha],
        particles: scene.particles,
        replicas: 1,
        restitution: scene.restitution,
        scene: name.to_string(),
        simd: None,
        status: Status::Ok,
        volume_fraction: scene.volume_fraction,
        wall_s: None,
    });
    write_record(&dir.join("summary.json"), &summary)
}
