//! `hardsoft calibrate`: runs the MD sweep and the ED `α` grid of every
//! point and hands the folders to the calibration analysis
//! ([`hardsoft_checks::calibration`]).

use crate::commands::shards::{run_share, Planned, SharePlan};
use anyhow::{bail, Context};
pub use hardsoft_checks::calibration::describe;
use hardsoft_checks::calibration::{self, CalibrationRecord, Point, PointRecord, Skipped, COLUMNS};
use hardsoft_checks::calibration_layout::{self as layout, PlannedRun};
use hardsoft_checks::calibration_map::{MapMember, MapRecord, MAP_FILE};
use hardsoft_core::scene::Calibrate;
use hardsoft_core::Scene;
use hardsoft_reports::data::{failed_run_of, finished_run_of};
use hardsoft_runner::run::{self, RunOptions};
use hardsoft_runner::shard::Shard;
use hardsoft_series::{write_record, Cell, Table};
use std::path::{Path, PathBuf};

/// The scene's calibration settings, checked.
fn settings(scene: &Scene) -> anyhow::Result<Calibrate> {
    let cal = scene.calibrate.clone().unwrap_or_default();
    let mut with_cal = scene.clone();
    with_cal.calibrate = Some(cal.clone());
    with_cal.validate().context("the scene cannot be calibrated").map_err(hardsoft_series::bad_input)?;
    Ok(cal)
}

fn planned(name: &str, r: PlannedRun) -> Planned {
    Planned { name: name.to_string(), scene: r.scene, dir: r.dir }
}

/// The map of `α`: calibrations of several scenes, each into its own
/// folder below the map's (docs/manual.md, "The map of α").
pub const MAP: (&str, &[&str]) = (
    "calibrate-map",
    &[
        "calibrate-map-tc0.3",
        "calibrate-map-tc1",
        "calibrate-map-n1000",
        "calibrate-map-2d",
        "calibrate-map-n8000",
        "calibrate-map-tc0.1",
        "calibrate-map-tc0.03",
    ],
);

pub fn is_map(spec: &str) -> bool {
    spec == MAP.0
}

/// The map's calibrations with `--set` applied, checked.
fn map_members(sets: &[String]) -> anyhow::Result<Vec<(String, Scene)>> {
    MAP.1
        .iter()
        .map(|m| {
            let (name, scene) = hardsoft_reference::scenes::load_with(m, sets)?;
            settings(&scene)?;
            Ok((name, scene))
        })
        .collect()
}

/// `hardsoft calibrate calibrate-map`: writes `calibration-map.json`, then
/// calibrates each member into `out/<member>/` (finished runs are reused,
/// so running it again continues where it stopped). Returns the lines to
/// print.
pub fn calibrate_map(sets: &[String], out: &Path, progress: bool) -> anyhow::Result<String> {
    let members = map_members(sets)?;
    let record = MapRecord {
        format_version: 1,
        name: MAP.0.to_string(),
        members: members.iter().map(|(n, s)| MapMember { name: n.clone(), scene_toml: s.to_toml() }).collect(),
    };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    write_record(&out.join(MAP_FILE), &record)?;
    let mut lines = String::new();
    for (name, scene) in &members {
        lines.push_str(&format!("{name}:\n"));
        match calibrate(name, scene, &out.join(name), true, progress) {
            Ok(done) => lines.push_str(&calibration::describe(&done.points, &done.skipped)),
            // Every point of the member stopped (soft spheres overlapping
            // beyond max_overlap): a finding of the map, not its failure.
            Err(e) if e.to_string().starts_with("no point of the calibration") => {
                lines.push_str(&format!("{e:#}\n"));
            }
            Err(e) => return Err(e),
        }
    }
    lines.push_str(&format!("report it with: hardsoft report {}\n", out.display()));
    Ok(lines)
}

/// The default output folder of the calibration of the scene `name`.
pub fn default_out(name: &str) -> PathBuf {
    if is_map(name) {
        return PathBuf::from("runs").join(name);
    }
    PathBuf::from("runs").join(format!("calibrate-{name}"))
}

/// The runs of `hardsoft calibrate SPEC` (per point the MD sweep and the
/// ED `α` grids) into `out` [default: [`default_out`]], with `--set`
/// `sets`: the one plan of both `--shard K/M` and `hardsoft slurm`.
/// Creates nothing.
pub fn share_plan(spec: &str, sets: &[String], out: Option<&Path>) -> anyhow::Result<SharePlan> {
    if is_map(spec) {
        let out = out.map_or_else(|| default_out(spec), Path::to_path_buf);
        let mut runs = Vec::new();
        for (name, _) in map_members(sets)? {
            runs.extend(share_plan(&name, sets, Some(&out.join(&name)))?.runs);
        }
        let args = sets.iter().flat_map(|s| ["--set".to_string(), s.clone()]).collect();
        return Ok(SharePlan { command: "calibrate", spec: spec.to_string(), out, runs, args });
    }
    let (name, scene) = hardsoft_reference::scenes::load_with(spec, sets)?;
    let out = out.map_or_else(|| default_out(&name), Path::to_path_buf);
    let cal = settings(&scene)?;
    let mut runs = Vec::new();
    for (_, point) in layout::plan(&scene, &cal, &out) {
        runs.extend(point.mds.into_iter().map(|(_, md)| planned(&name, md)));
        runs.extend(point.eds.into_iter().map(|e| planned(&name, e.ed)));
        runs.extend(point.contacts.into_iter().map(|c| planned(&name, c)));
    }
    let args = sets.iter().flat_map(|s| ["--set".to_string(), s.clone()]).collect();
    Ok(SharePlan { command: "calibrate", spec: spec.to_string(), out, runs, args })
}

/// `hardsoft calibrate SPEC --shard K/M`: shard K/M of every run of the
/// calibration, dealt by cost over all of them, into `OUT/shards/K/`;
/// returns the merge commands and the command that then only fits.
pub fn calibrate_share(
    spec: &str,
    sets: &[String],
    out: Option<&Path>,
    shard: Shard,
    progress: bool,
) -> anyhow::Result<String> {
    run_share(&share_plan(spec, sets, out)?, shard, progress, false)
}

/// `hardsoft calibrate`: runs and fits every point, writes
/// `calibration.csv` and `calibration.json` into `out`. Runs already
/// finished in `out` (of the same scene: a merge of shards, or an earlier
/// calibration) are fitted as they are.
pub fn calibrate(name: &str, scene: &Scene, out: &Path, force: bool, progress: bool) -> anyhow::Result<Calibrated> {
    let cal = settings(scene)?;
    if out.join("calibration.csv").exists() && !force {
        return Err(hardsoft_series::refuse(format_args!(
            "{} already holds a calibration; choose another --out or pass --force",
            out.display()
        )));
    }
    // One command at a time in the folder (it creates it).
    let _lock = hardsoft_series::FolderLock::take(out)?;
    let mut points = Vec::new();
    let mut skipped = Vec::new();
    for (sub, runs) in layout::plan(scene, &cal, out) {
        let mut stopped = Vec::new();
        for (start, md) in &runs.mds {
            if let Some(why) = ensure(name, md, progress)? {
                stopped.push(*start);
                skipped.push(Skipped::new(&sub, start.name(), "md", why));
            }
        }
        for c in &runs.contacts {
            // Not needed for the fit: a stop only leaves the statistics out.
            if let Some(why) = ensure(name, c, progress)? {
                eprintln!("the contact statistics of {} stopped: {why}", c.dir.display());
            }
        }
        for e in runs.eds.iter().filter(|_| stopped.len() < runs.mds.len()) {
            if let Some(why) = ensure(name, &e.ed, progress)? {
                skipped.push(Skipped::new(&sub, "shared", "ed", why));
                continue;
            }
            for (start, case_scene, case_dir) in e.md_cases.iter().filter(|c| !stopped.contains(&c.0)) {
                for &energy in &cal.energy.0 {
                    let how = (*start, energy);
                    points.push(calibration::analyse(&sub, &cal, how, case_scene, case_dir, &e.ed.scene, &e.ed.dir)?);
                }
            }
        }
    }
    if points.is_empty() {
        let why = skipped.first().map_or(String::new(), |s: &Skipped| format!(": {}", s.reason));
        bail!("no point of the calibration could be fitted{why}");
    }
    let mut t = Table::new(&COLUMNS);
    for p in &points {
        t.push(vec![
            Cell::from(p.tau_c0),
            Cell::from(p.fit.alpha),
            Cell::from(p.fit.lo),
            Cell::from(p.fit.hi),
            Cell::from(p.volume_fraction),
            Cell::from(p.restitution),
            Cell::from(p.contact_time),
            Cell::from(scene.replicas),
            Cell::from(p.tau_window[0]),
            Cell::from(p.tau_window[1]),
            Cell::from(p.fit.objective),
            Cell::from((p.fit.objective / p.samples as f64).sqrt()),
            Cell::from(p.fit.at_grid_edge),
            Cell::from(p.md_multi_contact_fraction),
            Cell::from(p.ed_tc_elastic_fraction_alpha1),
            Cell::from(p.ed_tc_elastic_fraction_alpha),
            Cell::from(p.md_max_excess),
            Cell::from(p.ed_max_excess_alpha1),
            Cell::from(p.start),
            Cell::from(p.energy),
        ]);
    }
    t.write(&out.join("calibration.csv"))?;
    let record = CalibrationRecord {
        alpha_grid: cal.alpha.clone(),
        interval: "95 %: alpha ± t(0.975, m-1) · jackknife standard error over the m replicas (ED and MD left out \
                   together)"
            .into(),
        objective: "S(alpha) = sum over samples with tau in the window of [ln mean E_ED(alpha t_c) - ln mean \
                    E_MD(t_c)]^2 (least squares on ln(E/E_tau)); mean over replicas; ln E_ED interpolated in alpha by \
                    a natural cubic spline through the grid; minimised by Brent's method"
            .into(),
        points: points.iter().map(PointRecord::from).collect(),
        replicas: scene.replicas,
        scene: name.to_string(),
        skipped: skipped.clone(),
    };
    write_record(&out.join("calibration.json"), &record)?;
    Ok(Calibrated { points, skipped })
}

/// What `hardsoft calibrate` fitted, and the points it could not.
pub struct Calibrated {
    pub points: Vec<Point>,
    pub skipped: Vec<Skipped>,
}

/// Runs `r` unless its folder holds a finished run of its scene; a run of
/// the scene that a guard stopped (there or now: an unphysical soft-sphere
/// overlap, an inelastic collapse) gives its diagnosis instead, since the
/// point cannot be fitted and running it again stops the same way.
fn ensure(name: &str, r: &PlannedRun, progress: bool) -> anyhow::Result<Option<String>> {
    if finished_run_of(&r.dir, &r.scene) {
        return Ok(None);
    }
    if let Some(why) = failed_run_of(&r.dir, &r.scene) {
        return Ok(Some(why));
    }
    match run::run(name, &r.scene, &RunOptions { force: true, progress, ..RunOptions::new(&r.dir) }) {
        Ok(_) => Ok(None),
        Err(e) if hardsoft_series::refusal::is_guard_stop(&e) => Ok(Some(format!("{e:#}"))),
        Err(e) => Err(e),
    }
}
