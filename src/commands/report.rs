//! `hardsoft report`: resolves what to report on, makes the runs the report
//! needs and is missing (scene runs, work-precision runs), then hands the
//! folders to the renderer ([`hardsoft_reports::render`]).

use crate::commands::shards::{run_share, Planned, SharePlan};
use anyhow::Context;
use hardsoft_core::scene::EngineKind;
use hardsoft_core::Scene;
use hardsoft_md::{phase_sweep, ContactLaw};
use hardsoft_reference::scenes;
use hardsoft_reports::workprecision::{BinaryCurve, Settings};
use hardsoft_reports::{calibration, data, stress, Plan, PlannedRun, ReportResult, WorkPrecisionRuns};
use hardsoft_runner::run::{self, RunOptions};
use hardsoft_runner::shard::Shard;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Reports made of several scenes.
pub const COMPOSITES: &[(&str, &[&str])] = &[
    ("fig2", &["fig2-left", "fig2-right"]),
    // Figs. 1, 3, 4, 5: the 2D cluster-growth runs, one per restitution,
    // and the saturation regime over replicas.
    ("fig1", &["fig1-r0.99", "fig1-r0.95", "fig1-r0.9", "fig1-r0.8", "fig1-saturation"]),
    // Cluster growth in 3D over replicas, beside the 2D runs at the same r:
    // the paper's "independently of r and D".
    ("fig1-3d", &["fig1-3d-r0.9", "fig1-3d-r0.8", "fig1-r0.9", "fig1-r0.8"]),
];

/// Other names of a composite: Fig. 4 comes from the runs of Fig. 1.
pub const ALIASES: &[(&str, &str)] = &[("fig4", "fig1")];

/// Names under `reports/` that belong to the source tree, never to a report.
const RESERVED: &[&str] = &["Cargo.toml", "src", "examples", "README.md"];

#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    /// Output folder (default: `reports/<name>`; for a run folder, that folder).
    pub out: Option<PathBuf>,
    /// Fewer replicas, a shorter τ range, smaller systems; the page says so.
    pub quick: bool,
    /// Run LAMMPS/LIGGGHTS even where a recorded reference exists.
    pub rerun_references: bool,
    /// Work-precision diagrams: `None` = for the scenes that ask for them
    /// (`fig2-right`), `Some(b)` = for every scene with MD, or none.
    pub work_precision: Option<bool>,
    pub progress: bool,
    /// `--set key=value` overrides of the scenes' keys.
    pub sets: Vec<String>,
    /// Embed every plot in `report.html`, so that the file alone shows them.
    pub single_file: bool,
}

/// What to report on.
enum Input {
    /// A scene to run (if not run already) under `out/runs/<name>`.
    Scene(String, Box<Scene>),
    /// A finished run folder.
    RunDir(PathBuf),
}

fn is_run_dir(p: &Path) -> bool {
    p.is_dir() && p.join("scene.toml").is_file()
}

fn folder_name(path: &Path, default: &str) -> String {
    path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| default.into())
}

/// What `spec` names: the report's name and its inputs.
fn resolve(spec: &str, path: &Path, special_dir: bool, sets: &[String]) -> anyhow::Result<(String, Vec<Input>)> {
    if (special_dir || is_run_dir(path)) && !sets.is_empty() {
        return Err(hardsoft_series::refuse(format_args!(
            "--set changes a scene before it runs; {spec} is a finished folder: report it without --set"
        )));
    }
    if special_dir {
        return Ok((folder_name(path, "calibration"), Vec::new()));
    }
    if is_run_dir(path) {
        return Ok((folder_name(path, "run"), vec![Input::RunDir(path.to_path_buf())]));
    }
    if path.is_dir() && !COMPOSITES.iter().any(|(n, _)| *n == spec) && !scenes::BUILTIN.iter().any(|(n, _)| *n == spec)
    {
        // A folder that happens to share a built-in name does not hide it.
        return Err(hardsoft_series::refuse(format_args!(
            "{spec} is a folder but holds no run (no scene.toml): give a run folder, a scene file or a built-in scene"
        )));
    }
    if let Some((n, parts)) = COMPOSITES.iter().find(|(n, _)| *n == spec) {
        let inputs = parts
            .iter()
            .map(|p| scenes::load_with(p, sets).map(|(n, s)| Input::Scene(n, Box::new(s))))
            .collect::<anyhow::Result<Vec<_>>>()?;
        return Ok((n.to_string(), inputs));
    }
    let (n, s) = scenes::load_with(spec, sets).map_err(|e| {
        let composite: Vec<&str> = COMPOSITES.iter().map(|c| c.0).collect();
        e.context(format!("reports of several scenes: {}", composite.join(", ")))
    })?;
    Ok((n.clone(), vec![Input::Scene(n, Box::new(s))]))
}

/// The default output folder `reports/<name>` must not be one of the
/// source tree's own entries there.
fn check_out(out: &Path) -> anyhow::Result<()> {
    let mut parts = out.components().filter(|c| !matches!(c, std::path::Component::CurDir));
    let first = parts.next().map(|c| c.as_os_str().to_string_lossy().into_owned());
    let second = parts.next().map(|c| c.as_os_str().to_string_lossy().into_owned());
    if first.as_deref() == Some("reports") {
        if let Some(name) = second.filter(|n| RESERVED.contains(&n.as_str())) {
            return Err(hardsoft_series::refuse(format_args!(
                "--out = {}: reports/{name} belongs to the source tree (reserved names under reports/: {}); \
                 choose another name",
                out.display(),
                RESERVED.join(", ")
            )));
        }
    }
    Ok(())
}

/// What a report is of, and where it goes.
struct Target {
    spec: String,
    path: PathBuf,
    name: String,
    inputs: Vec<Input>,
    out: PathBuf,
    calibration_dir: bool,
    stress_dir: bool,
    map_dir: bool,
}

fn target(spec: &str, opts: &ReportOptions) -> anyhow::Result<Target> {
    let spec = ALIASES.iter().find(|(a, _)| *a == spec).map(|(_, n)| *n).unwrap_or(spec);
    let path = Path::new(spec);
    let map_dir = hardsoft_checks::calibration_map::is_map_dir(path);
    let calibration_dir = !map_dir && calibration::is_calibration_dir(path);
    let stress_dir = !calibration_dir && !map_dir && stress::is_stress_dir(path);
    let special = calibration_dir || stress_dir || map_dir;
    let (name, inputs) = resolve(spec, path, special, &opts.sets)?;
    let out = match (&opts.out, inputs.first()) {
        (Some(o), _) => o.clone(),
        (None, Some(Input::RunDir(p))) => p.clone(),
        (None, None) if special => path.to_path_buf(),
        _ => PathBuf::from("reports").join(if opts.quick { format!("{name}-quick") } else { name.clone() }),
    };
    check_out(&out)?;
    Ok(Target {
        spec: spec.to_string(),
        path: path.to_path_buf(),
        name,
        inputs,
        out,
        calibration_dir,
        stress_dir,
        map_dir,
    })
}

/// The scene a report runs for `s` (`--quick` makes it smaller), and the note that says so.
fn scene_of(s: &Scene, opts: &ReportOptions) -> (Scene, Option<String>) {
    if opts.quick {
        quick_scene(s)
    } else {
        (s.clone(), None)
    }
}

/// Whether the report of `input` (a run of `scene`) has work-precision diagrams.
fn wants_work_precision(input: &Input, scene: &Scene, opts: &ReportOptions) -> bool {
    match opts.work_precision {
        Some(b) => b && scene.has_engine(EngineKind::Md),
        None => matches!(input, Input::Scene(n, _) if n == "fig2-right"),
    }
}

/// The runs `hardsoft report SPEC` needs (its scenes' and their
/// work-precision runs) and the options every command line made from
/// them carries: the one plan of both `--shard K/M` and `hardsoft slurm`.
/// Creates nothing.
pub fn share_plan(spec: &str, opts: &ReportOptions) -> anyhow::Result<SharePlan> {
    let t = target(spec, opts)?;
    let mut runs = Vec::new();
    for input in &t.inputs {
        let Input::Scene(n, s) = input else {
            return Err(hardsoft_series::refuse(format_args!(
                "{} is a run folder: a report of it runs nothing, so it has no shards",
                t.path.display()
            )));
        };
        let scene = scene_of(s, opts).0;
        if wants_work_precision(input, &scene, opts) {
            let settings = Settings::for_scene(&scene, opts.quick);
            let wp_dir = t.out.join("runs").join(format!("{n}-wp"));
            for (name, toml, sub) in settings.runs() {
                let scene = Scene::from_toml(&toml).with_context(|| format!("work-precision scene {name}"))?;
                runs.push(Planned { name: name.to_string(), scene, dir: wp_dir.join(sub) });
            }
        }
        runs.push(Planned { name: n.clone(), scene, dir: t.out.join("runs").join(n) });
    }
    if runs.is_empty() {
        return Err(hardsoft_series::refuse(format_args!("{}: this report runs nothing, so it has no shards", t.spec)));
    }
    let mut args = Vec::new();
    if opts.quick {
        args.push("--quick".to_string());
    }
    if let Some(b) = opts.work_precision {
        args.extend(["--work-precision".to_string(), b.to_string()]);
    }
    if opts.rerun_references {
        args.push("--rerun-references".to_string());
    }
    for set in &opts.sets {
        args.extend(["--set".to_string(), set.clone()]);
    }
    Ok(SharePlan { command: "report", spec: t.spec, out: t.out, runs, args })
}

/// `hardsoft report SPEC --shard K/M`: runs shard K/M of every run the
/// report needs, dealt by cost over all of them, into `OUT/shards/K/`;
/// returns the merge commands to run once every shard is done, and the
/// report's command.
pub fn report_share(spec: &str, opts: &ReportOptions, shard: Shard) -> anyhow::Result<String> {
    let plan = share_plan(spec, opts)?;
    run_share(&plan, shard, opts.progress, opts.rerun_references)
}

/// `hardsoft report SPEC`: a built-in or composite name, a scene file, or a
/// finished run folder.
pub fn report(spec: &str, opts: &ReportOptions) -> anyhow::Result<ReportResult> {
    let started = Instant::now();
    let Target { spec, path, name, inputs, out, calibration_dir, stress_dir, map_dir } = target(spec, opts)?;
    // One command at a time in the report's folder (it creates it).
    let _lock = hardsoft_series::FolderLock::take(&out)?;
    if inputs.len() > 1 {
        // Side by side: a single-replica ED run uses one core.
        inputs.par_iter().try_for_each(|input| match input {
            Input::Scene(n, s) => {
                let scene = scene_of(s, opts).0;
                ensure_run(n, &scene, &out.join("runs").join(n), &ReportOptions { progress: false, ..opts.clone() })
            }
            Input::RunDir(_) => Ok(()),
        })?;
    }
    let mut runs = Vec::new();
    for input in &inputs {
        let (run_name, dir, note, scene) = match input {
            Input::RunDir(p) => (name.clone(), p.clone(), None, read_scene(p)?),
            Input::Scene(n, s) => {
                let (scene, note) = scene_of(s, opts);
                let dir = out.join("runs").join(n);
                ensure_run(n, &scene, &dir, opts)?;
                (n.clone(), dir, note, scene)
            }
        };
        let work_precision = if wants_work_precision(input, &scene, opts) {
            let settings = Settings::for_scene(&scene, opts.quick);
            let wp_dir = out.join("runs").join(format!("{run_name}-wp"));
            let binary = work_precision_runs(&settings, &wp_dir, opts)?;
            Some(WorkPrecisionRuns { settings, dir: wp_dir, binary })
        } else {
            None
        };
        runs.push(PlannedRun { name: run_name, dir, note, work_precision });
    }
    let plan = Plan {
        name,
        spec,
        out,
        quick: opts.quick,
        runs,
        calibration_dir: calibration_dir.then(|| path.clone()),
        calibration_map_dir: map_dir.then(|| path.clone()),
        stress_dir: stress_dir.then(|| path.clone()),
        single_file: opts.single_file,
    };
    hardsoft_reports::render(&plan, started)
}

fn read_scene(dir: &Path) -> anyhow::Result<Scene> {
    let p = dir.join("scene.toml");
    let text = std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    Scene::from_toml(&text).with_context(|| p.display().to_string())
}

/// Runs `scene` into `dir` unless a finished run of the same scene is there.
/// LAMMPS/LIGGGHTS series come from `reference/data/` where a recording of
/// the same work exists, unless `--rerun-references`.
fn ensure_run(name: &str, scene: &Scene, dir: &Path, opts: &ReportOptions) -> anyhow::Result<()> {
    if data::finished_run_of(dir, scene) {
        return Ok(());
    }
    let ropts = RunOptions {
        force: true,
        progress: opts.progress,
        rerun_references: opts.rerun_references,
        ..RunOptions::new(dir)
    };
    run::run(name, scene, &ropts)?;
    Ok(())
}

/// Makes the small runs of the work-precision diagrams (cached under
/// `dir`) and computes the binary-collision curves.
fn work_precision_runs(s: &Settings, dir: &Path, opts: &ReportOptions) -> anyhow::Result<Vec<(f64, BinaryCurve)>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for (name, toml, sub) in s.runs() {
        let scene = Scene::from_toml(&toml).with_context(|| format!("work-precision scene {name}"))?;
        ensure_run(name, &scene, &dir.join(sub), opts)?;
    }
    // Binary collisions: head-on, over 32 contact phases, peak overlap ≈ 1 % of σ.
    let mut binary = Vec::new();
    for &r in &s.binary_restitutions {
        let law = ContactLaw::new(1.0, r, 1.0, false)?;
        let mut pts = Vec::new();
        for &spc in &s.binary_steps_per_contact {
            let sweep = phase_sweep::<3>(&law, 1.0 / spc, 1.0, 0.01 * std::f64::consts::PI, 0.0, 32)?;
            let worst = sweep.worst_restitution_error(r);
            let re = sweep.mean_restitution();
            let dissipation = ((1.0 - re * re) / (1.0 - r * r) - 1.0).abs();
            pts.push((1.0 / spc, worst, dissipation));
        }
        binary.push((r, pts));
    }
    Ok(binary)
}

/// The scene of a quick report, and what was changed.
pub fn quick_scene(scene: &Scene) -> (Scene, Option<String>) {
    let mut s = scene.clone();
    let mut changed = Vec::new();
    if s.replicas > 2 {
        changed.push(format!("replicas {} → 2", s.replicas));
        s.replicas = 2;
    }
    let has_md = s.engines.iter().any(|e| *e != EngineKind::Ed);
    if let Some(tau) = s.stop.tau {
        // MD costs grow as τ/τ_c(0) (LAMMPS most): τ ≤ 1 keeps --quick under
        // 2 minutes (measured 2 min 16 s with τ ≤ 2 and one core busy).
        let cap = if has_md { 1.0 } else { 10.0 };
        if tau > cap {
            changed.push(format!("τ range {tau} → {cap}"));
            s.stop.tau = Some(cap);
            // Snapshots past the shortened stop cannot be taken: left out
            // (the scene refuses them), and the page says which.
            let (kept, dropped): (Vec<f64>, Vec<f64>) = s.output.snapshots.iter().partition(|&&t| t <= cap);
            if !dropped.is_empty() {
                let list: Vec<String> = dropped.iter().map(|t| format!("{t}")).collect();
                changed.push(format!("snapshots at τ = {} left out (past the stop)", list.join(", ")));
                s.output.snapshots = kept;
                if s.output.snapshots.is_empty() {
                    s.output.snapshot_zoom = None;
                }
            }
        }
    }
    if !has_md && s.particles > 2000 {
        changed.push(format!("N {} → 2000", s.particles));
        s.particles = 2000;
    }
    if s.output.samples > 30 {
        s.output.samples = 30;
    }
    let note =
        (!changed.is_empty()).then(|| format!("Quick report: {} (the scene asks for more).", changed.join(", ")));
    (s, note)
}

#[cfg(test)]
mod tests {
    use super::check_out;
    use std::path::Path;

    #[test]
    fn a_report_may_not_overwrite_the_crate_under_reports() {
        for name in ["src", "examples", "Cargo.toml", "README.md"] {
            let e = check_out(&Path::new("reports").join(name)).unwrap_err().to_string();
            assert!(e.contains(&format!("reports/{name}")), "{e}");
        }
        assert!(check_out(Path::new("./reports/src")).is_err());
        for ok in ["reports/fig2", "reports/fig2-quick", "runs/x", "elsewhere/src"] {
            check_out(Path::new(ok)).unwrap();
        }
    }
}
