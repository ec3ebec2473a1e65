//! A finished run folder read back for a report: the resolved scene, each
//! case's series per engine (ensemble mean, confidence columns, and the
//! replicas), wall times, summary and provenance.

use anyhow::{bail, Context};
use hardsoft_core::Scene;
use hardsoft_series::provenance::Provenance;
use hardsoft_series::{read_provenance, read_summary, Series, Summary};
use std::path::{Path, PathBuf};

/// One engine's series in one case.
pub struct EngineData {
    /// `ed`, `md`, `lammps`, `liggghts`.
    pub engine: String,
    /// Where the series came from: the run, or a recorded reference file.
    pub source: String,
    pub tau: Vec<f64>,
    pub e: Vec<f64>,
    /// 95 % Student-t interval of the replica mean (absent for one replica).
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    pub se: Option<Vec<f64>>,
    pub fc: Vec<f64>,
    pub collisions_per_particle: Vec<f64>,
    /// Each replica's series (the top-level series itself for one replica).
    pub replicas: Vec<Series>,
    /// Engine wall time summed over replicas, s.
    pub wall_s: f64,
}

impl EngineData {
    /// Rows with a finite τ > 0 (log axes).
    pub fn rows(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.tau.len()).filter(|&k| self.tau[k].is_finite() && self.tau[k] > 0.0 && self.e[k].is_finite())
    }
}

pub struct CaseData {
    /// `tau_c0=0.3`, or empty without a sweep.
    pub label: String,
    pub scene: Scene,
    pub dir: PathBuf,
    /// `τ_c(0)` of the TC model.
    pub ed_tau_c0: f64,
    /// `τ_c(0)` of the soft spheres, when the scene has one.
    pub md_tau_c0: Option<f64>,
    pub engines: Vec<EngineData>,
}

impl CaseData {
    pub fn engine(&self, name: &str) -> Option<&EngineData> {
        self.engines.iter().find(|e| e.engine == name)
    }
}

pub struct RunData {
    pub name: String,
    pub scene: Scene,
    pub dir: PathBuf,
    pub cases: Vec<CaseData>,
    pub summary: Summary,
    /// `None` where the folder has none (or one this build cannot read).
    pub provenance: Option<Provenance>,
    pub scene_toml: String,
}

pub use hardsoft_series::summary::{failed_run_of, finished_run_of};

/// Reads a run folder. `recorded` gives, per engine name, a folder holding
/// that engine's series in place of the run's (same layout and columns).
pub fn load(name: &str, dir: &Path, recorded: &[(String, PathBuf)]) -> anyhow::Result<RunData> {
    let scene_toml = std::fs::read_to_string(dir.join("scene.toml"))
        .with_context(|| format!("{} holds no run (scene.toml missing)", dir.display()))?;
    let scene = Scene::from_toml(&scene_toml).with_context(|| format!("{}/scene.toml", dir.display()))?;
    let summary = read_summary(dir)
        .with_context(|| format!("{} holds no finished run: run it first (hardsoft run)", dir.display()))?;
    let provenance = read_provenance(dir).ok();
    if !summary.status().is_ok() {
        bail!("the run in {} did not finish (summary.json status \"{}\")", dir.display(), summary.status());
    }
    let sweep = scene.is_sweep();
    let m = scene.replicas;
    let mut cases = Vec::new();
    for (ci, case) in scene.cases().into_iter().enumerate() {
        let case_dir = if sweep { dir.join(&case.label) } else { dir.to_path_buf() };
        let case_summary = summary.cases().get(ci);
        let mut engines = Vec::new();
        let mut names: Vec<String> = case.scene.engine_names().iter().map(|s| s.to_string()).collect();
        // A series added to the run later (`hardsoft import --into`) is
        // listed in summary.json only.
        for e in case_summary.map(|c| c.engines.keys()).into_iter().flatten() {
            if !names.contains(e) {
                names.push(e.clone());
            }
        }
        for (e, _) in recorded {
            if !names.contains(e) {
                names.push(e.clone());
            }
        }
        for engine in names {
            let (base, source) = match recorded.iter().find(|(e, _)| *e == engine) {
                Some((_, p)) => {
                    let p = if sweep { p.join(&case.label) } else { p.clone() };
                    let src = format!("recorded reference {}", p.display());
                    (p, src)
                }
                None if case.scene.engine_names().contains(&engine.as_str()) => {
                    (case_dir.clone(), "this run".to_string())
                }
                None => (case_dir.clone(), "imported (hardsoft import)".to_string()),
            };
            let file = format!("{engine}.csv");
            let mean = Series::read(&base.join(&file))?;
            let replicas: Vec<Series> = if m > 1 {
                (0..m)
                    .map(|k| Series::read(&base.join(format!("replicas/{k}/{file}"))))
                    .collect::<anyhow::Result<_>>()?
            } else {
                vec![Series::read(&base.join(&file))?]
            };
            let col = |s: &Series, c: &str| s.col(c).map(<[f64]>::to_vec);
            let band = match (mean.col("E_lo"), mean.col("E_hi")) {
                (Ok(lo), Ok(hi)) => Some((lo.to_vec(), hi.to_vec())),
                _ => None,
            };
            let wall_s = match case_summary.and_then(|c| c.engines.get(&engine)) {
                Some(es) if !es.replicas.is_empty() => es.wall_times().iter().sum(),
                Some(es) => es.wall_s.unwrap_or(f64::NAN),
                None => f64::NAN,
            };
            engines.push(EngineData {
                tau: col(&mean, "tau")?,
                e: col(&mean, "E")?,
                se: col(&mean, "E_se").ok(),
                band,
                fc: col(&mean, "fc").unwrap_or_default(),
                collisions_per_particle: col(&mean, "collisions_per_particle").unwrap_or_default(),
                replicas,
                wall_s,
                source,
                engine,
            });
        }
        let ed_tau_c0 = case.scene.ed_contact_time() / case.scene.enskog_time0();
        let md_tau_c0 = case.scene.md_contact_time().map(|t| t / case.scene.enskog_time0());
        cases.push(CaseData { label: case.label, ed_tau_c0, md_tau_c0, scene: case.scene, dir: case_dir, engines });
    }
    Ok(RunData { name: name.to_string(), scene, dir: dir.to_path_buf(), cases, summary, provenance, scene_toml })
}
