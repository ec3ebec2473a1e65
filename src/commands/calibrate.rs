//! `hardsoft calibrate`: runs the MD sweep and the ED `α` grid of every
//! point and hands the folders to the calibration analysis
//! ([`hardsoft_checks::calibration`]).

use crate::commands::shards::{run_share, Planned, SharePlan};
use anyhow::Context;
pub use hardsoft_checks::calibration::describe;
use hardsoft_checks::calibration::{self, CalibrationRecord, Point, PointRecord, COLUMNS};
use hardsoft_core::scene::{Calibrate, EngineKind, Param};
use hardsoft_core::Scene;
use hardsoft_reports::data::finished_run_of;
use hardsoft_runner::run::{self, RunOptions};
use hardsoft_runner::shard::Shard;
use hardsoft_series::{write_record, Cell, Table};
use std::path::{Path, PathBuf};

/// The calibration's points: the scene's own (ν, r), then each further
/// volume fraction at its r, and each further restitution at its ν.
fn grid(scene: &Scene, cal: &Calibrate) -> Vec<(f64, f64)> {
    let nus: Vec<f64> = std::iter::once(scene.volume_fraction).chain(cal.volume_fraction.iter().copied()).collect();
    let rs: Vec<f64> = std::iter::once(scene.restitution).chain(cal.restitution.iter().copied()).collect();
    let mut grid = Vec::new();
    for &nu in &nus {
        grid.push((nu, scene.restitution));
    }
    for &r in rs.iter().skip(1) {
        grid.push((scene.volume_fraction, r));
    }
    grid
}

/// The scene of one point and its folder under `out`.
fn point(scene: &Scene, (nu, r): (f64, f64), out: &Path) -> (Scene, PathBuf) {
    let mut sub = scene.clone();
    sub.volume_fraction = nu;
    sub.restitution = r;
    sub.calibrate = None;
    (sub, out.join(format!("nu{nu}-r{r}")))
}

/// The scene's calibration settings, checked.
fn settings(scene: &Scene) -> anyhow::Result<Calibrate> {
    let cal = scene.calibrate.clone().unwrap_or_default();
    let mut with_cal = scene.clone();
    with_cal.calibrate = Some(cal.clone());
    with_cal.validate().context("the scene cannot be calibrated").map_err(hardsoft_series::bad_input)?;
    Ok(cal)
}

/// The runs of one point: the MD sweep of contact times, then per MD case
/// the ED `α` grid (its scene, the MD case's scene and folder).
struct PointRuns {
    md: Planned,
    eds: Vec<(Planned, Scene, PathBuf)>,
}

fn point_runs(name: &str, scene: &Scene, cal: &Calibrate, dir: &Path) -> PointRuns {
    let mut md_scene = scene.clone();
    md_scene.engines = vec![EngineKind::Md];
    let md_dir = dir.join("md");
    let te0 = scene.enskog_time0();
    let mut eds = Vec::new();
    for case in md_scene.cases() {
        let case_dir = if md_scene.is_sweep() { md_dir.join(&case.label) } else { md_dir.clone() };
        let tc = case.scene.md_contact_time().expect("validated: [md] contact time");
        let mut ed_scene = case.scene.clone();
        ed_scene.engines = vec![EngineKind::Ed];
        ed_scene.ed.tau_c0 = None;
        ed_scene.ed.contact_time = Some(Param::Many(cal.alpha.iter().map(|a| a * tc).collect()));
        let ed_dir = dir.join(format!("ed-tau_c0-{}", tc / te0));
        eds.push((Planned { name: name.to_string(), scene: ed_scene, dir: ed_dir }, case.scene.clone(), case_dir));
    }
    PointRuns { md: Planned { name: name.to_string(), scene: md_scene, dir: md_dir }, eds }
}

/// The default output folder of the calibration of the scene `name`.
pub fn default_out(name: &str) -> PathBuf {
    PathBuf::from("runs").join(format!("calibrate-{name}"))
}

/// The runs of `hardsoft calibrate SPEC` (per point the MD sweep and the
/// ED `α` grids) into `out` [default: [`default_out`]], with `--set`
/// `sets`: the one plan of both `--shard K/M` and `hardsoft slurm`.
/// Creates nothing.
pub fn share_plan(spec: &str, sets: &[String], out: Option<&Path>) -> anyhow::Result<SharePlan> {
    let (name, scene) = hardsoft_reference::scenes::load_with(spec, sets)?;
    let out = out.map_or_else(|| default_out(&name), Path::to_path_buf);
    let cal = settings(&scene)?;
    let mut runs = Vec::new();
    for p in grid(&scene, &cal) {
        let (sub, dir) = point(&scene, p, &out);
        let point = point_runs(&name, &sub, &cal, &dir);
        runs.push(point.md);
        runs.extend(point.eds.into_iter().map(|(ed, _, _)| ed));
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
pub fn calibrate(name: &str, scene: &Scene, out: &Path, force: bool, progress: bool) -> anyhow::Result<Vec<Point>> {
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
    for p in grid(scene, &cal) {
        let (sub, dir) = point(scene, p, out);
        let runs = point_runs(name, &sub, &cal, &dir);
        ensure(&runs.md, progress)?;
        for (ed, case_scene, case_dir) in &runs.eds {
            ensure(ed, progress)?;
            points.push(calibration::analyse(&sub, &cal, case_scene, case_dir, &ed.scene, &ed.dir)?);
        }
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
    };
    write_record(&out.join("calibration.json"), &record)?;
    Ok(points)
}

/// Runs `r` unless its folder holds a finished run of its scene.
fn ensure(r: &Planned, progress: bool) -> anyhow::Result<()> {
    if finished_run_of(&r.dir, &r.scene) {
        return Ok(());
    }
    run::run(&r.name, &r.scene, &RunOptions { force: true, progress, ..RunOptions::new(&r.dir) })?;
    Ok(())
}
