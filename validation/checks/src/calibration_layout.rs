//! Where the runs of a calibration live: its points (ν, r), per point the
//! MD sweep of contact times for each MD start and the ED `α` grid of each
//! contact time. `hardsoft calibrate` runs these folders; the analysis and
//! the report read them. Pure planning: nothing here runs or reads.

use hardsoft_core::scene::{Calibrate, EngineKind, MdStart, Param};
use hardsoft_core::Scene;
use std::path::{Path, PathBuf};

/// The calibration's points: the scene's own (ν, r), then each further
/// volume fraction at its r, and each further restitution at its ν.
pub fn grid(scene: &Scene, cal: &Calibrate) -> Vec<(f64, f64)> {
    let mut grid = vec![(scene.volume_fraction, scene.restitution)];
    grid.extend(cal.volume_fraction.iter().map(|&nu| (nu, scene.restitution)));
    grid.extend(cal.restitution.iter().map(|&r| (scene.volume_fraction, r)));
    grid
}

/// The scene of one point and its folder under `out`.
pub fn point(scene: &Scene, (nu, r): (f64, f64), out: &Path) -> (Scene, PathBuf) {
    let mut sub = scene.clone();
    sub.volume_fraction = nu;
    sub.restitution = r;
    sub.calibrate = None;
    (sub, out.join(format!("nu{nu}-r{r}")))
}

/// `τ_c(0)` of an MD case: the value the scene gives (`[md] tau_c0`, so
/// 0.3 stays 0.3 at every ν), else `t_c/t_E(0)`.
pub fn tau_c0_of(case: &Scene) -> f64 {
    match &case.md.tau_c0 {
        Some(p) => p.first(),
        None => case.md_contact_time().expect("validated: [md] contact time") / case.enskog_time0(),
    }
}

/// The MD starts a calibration fits: `[calibrate] start`, else the
/// scene's own `[md] start`.
pub fn starts(scene: &Scene, cal: &Calibrate) -> Vec<MdStart> {
    cal.start.as_ref().map_or_else(|| vec![scene.md.start], |s| s.0.clone())
}

/// A run of the calibration: its scene and folder.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    pub scene: Scene,
    pub dir: PathBuf,
}

/// The runs of one point: per MD start the MD sweep of contact times
/// (`md/`, `md-soft-thermalized/`), and per contact time the ED `α` grid,
/// one for every start (ED always starts from the shared state).
#[derive(Clone, Debug)]
pub struct PointRuns {
    pub mds: Vec<(MdStart, PlannedRun)>,
    pub eds: Vec<EdRuns>,
    /// With `[calibrate] contacts`: per contact time, ED (TC at the MD's
    /// `t_c`, α = 1) and MD (the first start) from replica 0's state with
    /// `[observe] contacts`, in `contacts-tau_c0-<τ_c(0)>/`.
    pub contacts: Vec<PlannedRun>,
}

/// The ED `α` grid of one `[md]` contact time, and the MD case each start
/// fits against it (its scene and folder).
#[derive(Clone, Debug)]
pub struct EdRuns {
    pub ed: PlannedRun,
    pub md_cases: Vec<(MdStart, Scene, PathBuf)>,
}

/// The runs of the point `scene` (from [`point`]) in `dir`.
pub fn point_runs(scene: &Scene, cal: &Calibrate, dir: &Path) -> PointRuns {
    let mut mds = Vec::new();
    let mut eds: Vec<EdRuns> = Vec::new();
    let mut contacts = Vec::new();
    for (k, start) in starts(scene, cal).into_iter().enumerate() {
        let mut md_scene = scene.clone();
        md_scene.engines = vec![EngineKind::Md];
        md_scene.md.start = start;
        let md_dir = dir.join(start.md_dir_name());
        for (i, case) in md_scene.cases().into_iter().enumerate() {
            let case_dir = if md_scene.is_sweep() { md_dir.join(&case.label) } else { md_dir.clone() };
            if eds.len() == i {
                let tc = case.scene.md_contact_time().expect("validated: [md] contact time");
                let mut ed_scene = case.scene.clone();
                ed_scene.engines = vec![EngineKind::Ed];
                ed_scene.md.start = MdStart::Shared;
                ed_scene.ed.tau_c0 = None;
                ed_scene.ed.contact_time = Some(Param::Many(cal.alpha.iter().map(|a| a * tc).collect()));
                let ed_dir = dir.join(format!("ed-tau_c0-{}", tau_c0_of(&case.scene)));
                eds.push(EdRuns { ed: PlannedRun { scene: ed_scene, dir: ed_dir }, md_cases: Vec::new() });
            }
            eds[i].md_cases.push((start, case.scene.clone(), case_dir));
            if cal.contacts && k == 0 {
                let tc = case.scene.md_contact_time().expect("validated: [md] contact time");
                let mut c = case.scene.clone();
                c.engines = vec![EngineKind::Ed, EngineKind::Md];
                c.replicas = 1;
                c.observe.contacts = true;
                c.ed.tau_c0 = None;
                c.ed.contact_time = Some(Param::One(tc));
                let dir = dir.join(format!("contacts-tau_c0-{}", tau_c0_of(&case.scene)));
                contacts.push(PlannedRun { scene: c, dir });
            }
        }
        mds.push((start, PlannedRun { scene: md_scene, dir: md_dir }));
    }
    PointRuns { mds, eds, contacts }
}

/// Every point of the calibration of `scene` into `out`: its scene and runs.
pub fn plan(scene: &Scene, cal: &Calibrate, out: &Path) -> Vec<(Scene, PointRuns)> {
    grid(scene, cal)
        .into_iter()
        .map(|p| {
            let (sub, dir) = point(scene, p, out);
            let runs = point_runs(&sub, cal, &dir);
            (sub, runs)
        })
        .collect()
}
