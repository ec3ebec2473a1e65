//! `hardsoft calibrate`: runs the MD sweep and the ED `α` grid of every
//! point and hands the folders to the calibration analysis
//! ([`hardsoft_checks::calibration`]).

use anyhow::Context;
pub use hardsoft_checks::calibration::describe;
use hardsoft_checks::calibration::{self, CalibrationRecord, Point, PointRecord, COLUMNS};
use hardsoft_core::scene::{Calibrate, EngineKind, Param};
use hardsoft_core::Scene;
use hardsoft_runner::run::{self, RunOptions};
use hardsoft_series::{write_record, Cell, Table};
use std::path::{Path, PathBuf};

/// `hardsoft calibrate`: runs and fits every point, writes
/// `calibration.csv` and `calibration.json` into `out`.
pub fn calibrate(name: &str, scene: &Scene, out: &Path, force: bool, progress: bool) -> anyhow::Result<Vec<Point>> {
    let cal = scene.calibrate.clone().unwrap_or_default();
    let mut with_cal = scene.clone();
    with_cal.calibrate = Some(cal.clone());
    with_cal.validate().context("the scene cannot be calibrated").map_err(hardsoft_series::bad_input)?;
    if out.join("calibration.csv").exists() && !force {
        return Err(hardsoft_series::refuse(format_args!(
            "{} already holds a calibration; choose another --out or pass --force",
            out.display()
        )));
    }
    // One command at a time in the folder (it creates it).
    let _lock = hardsoft_series::FolderLock::take(out)?;
    let mut points = Vec::new();
    let nus: Vec<f64> = std::iter::once(scene.volume_fraction).chain(cal.volume_fraction.iter().copied()).collect();
    let rs: Vec<f64> = std::iter::once(scene.restitution).chain(cal.restitution.iter().copied()).collect();
    let mut grid = Vec::new();
    for &nu in &nus {
        grid.push((nu, scene.restitution));
    }
    for &r in rs.iter().skip(1) {
        grid.push((scene.volume_fraction, r));
    }
    for (nu, r) in grid {
        let mut sub = scene.clone();
        sub.volume_fraction = nu;
        sub.restitution = r;
        sub.calibrate = None;
        let dir = out.join(format!("nu{nu}-r{r}"));
        points.extend(calibrate_point(name, &sub, &cal, &dir, progress)?);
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

fn calibrate_point(
    name: &str,
    scene: &Scene,
    cal: &Calibrate,
    dir: &Path,
    progress: bool,
) -> anyhow::Result<Vec<Point>> {
    // MD: the scene's sweep of contact times, one run.
    let mut md_scene = scene.clone();
    md_scene.engines = vec![EngineKind::Md];
    let md_dir = dir.join("md");
    let opts = |out: PathBuf| RunOptions { force: true, progress, ..RunOptions::new(out) };
    run::run(name, &md_scene, &opts(md_dir.clone()))?;
    let te0 = scene.enskog_time0();
    let mut points = Vec::new();
    for case in md_scene.cases() {
        let case_dir = if md_scene.is_sweep() { md_dir.join(&case.label) } else { md_dir.clone() };
        let tc = case.scene.md_contact_time().expect("validated: [md] contact time");
        let mut ed_scene = case.scene.clone();
        ed_scene.engines = vec![EngineKind::Ed];
        ed_scene.ed.tau_c0 = None;
        ed_scene.ed.contact_time = Some(Param::Many(cal.alpha.iter().map(|a| a * tc).collect()));
        let ed_dir = dir.join(format!("ed-tau_c0-{}", tc / te0));
        run::run(name, &ed_scene, &opts(ed_dir.clone()))?;
        points.push(calibration::analyse(scene, cal, &case.scene, &case_dir, &ed_scene, &ed_dir)?);
    }
    Ok(points)
}
