//! Error against run time (work-precision diagrams, one point per setting):
//! the soft-sphere MD and LAMMPS against a converged reference and against
//! the J theory as `steps_per_contact` grows; the ED's statistical error as N
//! and the number of replicas grow; the binary-collision restitution error
//! against the step. Each is a small ordinary run of `hardsoft run`, cached
//! under the report's `runs/` folder.

use super::analysis::log_slope;
use super::html::Section;
use super::plot::{self, Figure, Panel, Series, Shape, PALETTE};
use anyhow::Context;
use hardsoft_checks::theory::{JSolution, Psi};
use hardsoft_core::Scene;
use hardsoft_series::output::write_json;
use hardsoft_series::stats::mean_se;
use hardsoft_series::summary::{CaseSummary, EngineSummary};
use hardsoft_series::{Series as Csv, Summary};
use serde_json::{json, Value};
use std::path::Path;

/// What the diagrams measure; all runs are 3D at the scene's ν and r.
#[derive(Clone, Debug)]
pub struct Settings {
    pub quick: bool,
    pub volume_fraction: f64,
    pub restitution: f64,
    /// MD: system size, replicas, τ range and τ_c(0) of the step sweep.
    pub md_particles: usize,
    pub md_replicas: usize,
    pub md_tau: f64,
    pub md_tau_c0: f64,
    pub steps_per_contact: Vec<f64>,
    /// Steps per contact of the converged reference.
    pub reference_steps_per_contact: f64,
    pub lammps: bool,
    /// ED: sizes at `ed_replicas_at_n` replicas, and replica counts at the smallest size.
    pub ed_particles: Vec<usize>,
    pub ed_replicas_at_n: usize,
    pub ed_replicas: Vec<usize>,
    pub ed_tau: f64,
    pub ed_tau_c0: f64,
    /// Binary collisions: steps per contact and restitutions.
    pub binary_steps_per_contact: Vec<f64>,
    pub binary_restitutions: Vec<f64>,
}

impl Settings {
    pub fn for_scene(scene: &Scene, quick: bool) -> Self {
        let lammps = scene.engines.iter().any(|e| e.name() == "lammps");
        if quick {
            Settings {
                quick,
                volume_fraction: scene.volume_fraction,
                restitution: scene.restitution,
                md_particles: 512,
                md_replicas: 2,
                md_tau: 0.5,
                md_tau_c0: 0.3,
                steps_per_contact: vec![5.0, 10.0, 20.0, 50.0],
                reference_steps_per_contact: 200.0,
                lammps,
                ed_particles: vec![250, 500, 1000],
                ed_replicas_at_n: 4,
                ed_replicas: vec![2, 4, 8],
                ed_tau: 2.0,
                ed_tau_c0: 0.3,
                binary_steps_per_contact: vec![5.0, 10.0, 20.0, 50.0, 100.0, 200.0],
                binary_restitutions: vec![scene.restitution, 0.9],
            }
        } else {
            Settings {
                quick,
                volume_fraction: scene.volume_fraction,
                restitution: scene.restitution,
                md_particles: 2197,
                md_replicas: 2,
                md_tau: 1.0,
                md_tau_c0: 0.3,
                // Dense at the coarse end: at r = 0.99 the error of E(τ = 1)
                // falls below the statistical floor of the paired comparison
                // (0.3 % with 2 replicas) from about t_c/10 (measured: 5.5 %,
                // 0.44 %, 0.097 % at 5, 10, 20), so the order is fitted
                // where the error stands above it.
                steps_per_contact: vec![5.0, 6.0, 7.0, 8.0, 10.0, 20.0, 50.0, 100.0, 200.0],
                // First order: the error at 500 is about 1 % of that at 5, below the
                // statistical floor of the paired comparison.
                reference_steps_per_contact: 500.0,
                lammps,
                ed_particles: vec![1000, 2000, 4000, 8000],
                ed_replicas_at_n: 4,
                ed_replicas: vec![2, 4, 8, 16],
                ed_tau: 10.0,
                ed_tau_c0: 0.3,
                binary_steps_per_contact: vec![5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0],
                binary_restitutions: vec![scene.restitution, 0.9],
            }
        }
    }

    /// The runs the diagrams read: (name, scene text, folder below the
    /// work-precision folder). The caller makes them; [`load`] reads them.
    pub fn runs(&self) -> Vec<(&'static str, String, String)> {
        let mut v = vec![
            ("wp-md", self.md_scene(&self.steps_per_contact, self.lammps), "md".to_string()),
            ("wp-md-ref", self.md_scene(&[self.reference_steps_per_contact], false), "md-ref".to_string()),
        ];
        let n0 = self.ed_particles[0];
        let m_max = self.max_replicas();
        v.push(("wp-ed", self.ed_scene(n0, m_max), format!("ed-n{n0}-m{m_max}")));
        for &n in &self.ed_particles {
            let m = self.ed_replicas_at_n;
            if !(n == n0 && m <= m_max) {
                v.push(("wp-ed", self.ed_scene(n, m), format!("ed-n{n}-m{m}")));
            }
        }
        v
    }

    fn max_replicas(&self) -> usize {
        *self.ed_replicas.iter().max().unwrap_or(&2)
    }

    fn md_scene(&self, spc: &[f64], with_lammps: bool) -> String {
        let engines = if with_lammps { "[\"md\", \"lammps\"]" } else { "[\"md\"]" };
        let list = spc.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", ");
        let spc = if spc.len() == 1 { list } else { format!("[{list}]") };
        format!(
            "description = \"work-precision: MD step sweep\"\ndim = 3\nparticles = {}\nvolume_fraction = {}\n\
             restitution = {}\nreplicas = {}\nengines = {engines}\n[stop]\ntau = {}\n[md]\ntau_c0 = {}\n\
             steps_per_contact = {spc}\n[output]\nsamples = 11\nspacing = \"linear\"\n",
            self.md_particles, self.volume_fraction, self.restitution, self.md_replicas, self.md_tau, self.md_tau_c0
        )
    }

    fn ed_scene(&self, n: usize, replicas: usize) -> String {
        format!(
            "description = \"work-precision: ED statistics\"\ndim = 3\nparticles = {n}\nvolume_fraction = {}\n\
             restitution = {}\nreplicas = {replicas}\nengines = [\"ed\"]\n[stop]\ntau = {}\n[ed]\ntau_c0 = {}\n\
             [output]\nsamples = 3\nspacing = \"linear\"\n",
            self.volume_fraction, self.restitution, self.ed_tau, self.ed_tau_c0
        )
    }
}

/// `(dt/t_c, worst |r_eff/r − 1|, dissipation error)` per step.
pub type BinaryCurve = Vec<(f64, f64, f64)>;

/// One point of a diagram.
#[derive(Clone, Debug)]
pub struct Point {
    pub setting: f64,
    pub wall_s: f64,
    pub error: f64,
    /// Statistical error of `error` (standard error), where known.
    pub noise: f64,
}

#[derive(Clone, Debug)]
pub struct WorkPrecision {
    /// Per engine (`md`, `lammps`): error against the reference and against J.
    pub md_reference: Vec<(String, Vec<Point>)>,
    pub md_theory: Vec<(String, Vec<Point>)>,
    pub reference_wall_s: f64,
    /// ED: relative standard error of E(τ_end) as N grows, and as replicas grow.
    pub ed_by_n: Vec<Point>,
    pub ed_by_replicas: Vec<Point>,
    /// Per restitution: (dt/t_c, worst |r_eff/r − 1| over phases, |(1 − r_eff²)/(1 − r²) − 1| of the mean).
    pub binary: Vec<(f64, BinaryCurve)>,
}

/// The summary of the run in `dir`.
fn summary_of(dir: &Path) -> anyhow::Result<Summary> {
    hardsoft_series::read_summary(dir)
}

/// Final E of each replica and each engine's wall time per replica.
fn finals(case_dir: &Path, engine: &str, replicas: usize) -> anyhow::Result<Vec<f64>> {
    (0..replicas)
        .map(|k| {
            let dir = if replicas == 1 { case_dir.to_path_buf() } else { case_dir.join(format!("replicas/{k}")) };
            let s = Csv::read(&dir.join(format!("{engine}.csv")))?;
            let e = s.col("E")?;
            e.last().copied().context("empty series")
        })
        .collect()
}

/// An engine's wall time per replica in one case (none where the case or
/// the engine is missing).
fn wall_of(case_summary: Option<&CaseSummary>, engine: &str) -> Vec<f64> {
    case_summary.and_then(|c| c.engines.get(engine)).map(EngineSummary::wall_times).unwrap_or_default()
}

/// Reads the runs of [`Settings::runs`] below `dir` into the diagrams'
/// points, with the binary-collision curves computed by the caller, and
/// writes them to `dir/workprecision.json`.
pub fn load(s: &Settings, dir: &Path, binary: Vec<(f64, BinaryCurve)>) -> anyhow::Result<WorkPrecision> {
    // MD step sweep (with LAMMPS at the same settings) and its reference.
    let sweep_dir = dir.join("md");
    let ref_dir = dir.join("md-ref");
    let ref_e = finals(&ref_dir, "md", s.md_replicas)?;
    let reference_wall_s: f64 = wall_of(summary_of(&ref_dir)?.cases().first(), "md").iter().sum();
    let j = JSolution::solve(s.md_tau_c0, Psi::ThirdOrder, s.md_tau * 1.001)?;
    let ref_tau = {
        let dir = if s.md_replicas == 1 { ref_dir.clone() } else { ref_dir.join("replicas/0") };
        *Csv::read(&dir.join("md.csv"))?.col("tau")?.last().context("empty")?
    };
    let summary = summary_of(&sweep_dir)?;
    let mut engines = vec!["md".to_string()];
    if s.lammps {
        engines.push("lammps".into());
    }
    let (mut md_reference, mut md_theory) = (Vec::new(), Vec::new());
    for engine in &engines {
        let (mut pr, mut pt) = (Vec::new(), Vec::new());
        for (ci, spc) in s.steps_per_contact.iter().enumerate() {
            let case_dir = sweep_dir.join(format!("md.steps_per_contact={spc}"));
            let case_dir =
                if case_dir.is_dir() { case_dir } else { sweep_dir.join(format!("steps_per_contact={spc}")) };
            let e = finals(&case_dir, engine, s.md_replicas)?;
            let wall: f64 = wall_of(summary.cases().get(ci), engine).iter().sum();
            // Paired with the reference (same initial states).
            let d: Vec<f64> = e.iter().zip(&ref_e).map(|(a, b)| a / b - 1.0).collect();
            let (m, se) = mean_se(&d);
            pr.push(Point { setting: *spc, wall_s: wall, error: m.abs(), noise: se });
            let tau_case = {
                let d = if s.md_replicas == 1 { case_dir.clone() } else { case_dir.join("replicas/0") };
                *Csv::read(&d.join(format!("{engine}.csv")))?.col("tau")?.last().context("empty")?
            };
            let th: Vec<f64> = e.iter().map(|x| x / j.energy(tau_case.min(j.tau_max())) - 1.0).collect();
            let (mt, st) = mean_se(&th);
            pt.push(Point { setting: *spc, wall_s: wall, error: mt.abs(), noise: st });
        }
        md_reference.push((engine.clone(), pr));
        md_theory.push((engine.clone(), pt));
    }
    let _ = ref_tau;
    // ED statistics: N at fixed replicas, replicas (a prefix of one large run) at the smallest N.
    let n0 = s.ed_particles[0];
    let m_max = s.max_replicas();
    let mut ed_by_n = Vec::new();
    let mut ed_by_replicas = Vec::new();
    let by_m_dir = dir.join(format!("ed-n{n0}-m{m_max}"));
    let by_m_e = finals(&by_m_dir, "ed", m_max)?;
    let by_m_wall = wall_of(summary_of(&by_m_dir)?.cases().first(), "ed");
    let rel_se = |e: &[f64]| {
        let (m, se) = mean_se(e);
        se / m
    };
    for &m in &s.ed_replicas {
        let m = m.min(m_max);
        ed_by_replicas.push(Point {
            setting: m as f64,
            wall_s: by_m_wall.iter().take(m).sum(),
            error: rel_se(&by_m_e[..m]),
            noise: f64::NAN,
        });
    }
    for &n in &s.ed_particles {
        let m = s.ed_replicas_at_n;
        let (e, wall) = if n == n0 && m <= m_max {
            (by_m_e[..m].to_vec(), by_m_wall.iter().take(m).sum())
        } else {
            let d = dir.join(format!("ed-n{n}-m{m}"));
            (finals(&d, "ed", m)?, wall_of(summary_of(&d)?.cases().first(), "ed").iter().sum())
        };
        ed_by_n.push(Point { setting: n as f64, wall_s: wall, error: rel_se(&e), noise: f64::NAN });
    }
    let wp = WorkPrecision { md_reference, md_theory, reference_wall_s, ed_by_n, ed_by_replicas, binary };
    write_json(&dir.join("workprecision.json"), &to_json(&wp))?;
    Ok(wp)
}

fn to_json(wp: &WorkPrecision) -> Value {
    let pts = |v: &[Point]| {
        v.iter()
            .map(|p| json!({ "setting": p.setting, "wall_s": p.wall_s, "error": p.error, "noise": p.noise }))
            .collect::<Vec<_>>()
    };
    json!({
        "md_reference": wp.md_reference.iter().map(|(e, p)| json!({ "engine": e, "points": pts(p) })).collect::<Vec<_>>(),
        "md_theory": wp.md_theory.iter().map(|(e, p)| json!({ "engine": e, "points": pts(p) })).collect::<Vec<_>>(),
        "reference_wall_s": wp.reference_wall_s,
        "ed_by_n": pts(&wp.ed_by_n),
        "ed_by_replicas": pts(&wp.ed_by_replicas),
        "binary": wp.binary.iter().map(|(r, p)| json!({ "restitution": r,
            "points": p.iter().map(|q| json!({ "dt_over_tc": q.0, "worst_restitution_error": q.1,
                "dissipation_error": q.2 })).collect::<Vec<_>>() })).collect::<Vec<_>>(),
    })
}

/// Order of the error in the step from the points above their noise floor
/// (error > 3 standard errors); `dt ∝ 1/steps_per_contact`.
fn step_order(points: &[Point]) -> Option<f64> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.error > 3.0 * if p.noise.is_finite() { p.noise } else { 0.0 })
        .map(|p| (1.0 / p.setting, p.error))
        .collect();
    if p.len() < 2 {
        None
    } else {
        log_slope(&p)
    }
}

fn order_text(o: Option<f64>) -> String {
    o.map(|o| format!("order {o:.2}")).unwrap_or_else(|| "order: too few points above the noise".into())
}

pub fn sections(
    wp: &WorkPrecision,
    s: &Settings,
    plots: &Path,
    stem: &str,
    prefix: &str,
    findings: &mut Vec<String>,
) -> anyhow::Result<Vec<Section>> {
    let d = Diagrams { wp, s, plots, stem, prefix };
    Ok(vec![md_section(&d, findings)?, ed_section(&d)?, binary_section(&d)?])
}

/// The measurements and settings of the diagrams, and where they go.
struct Diagrams<'a> {
    wp: &'a WorkPrecision,
    s: &'a Settings,
    plots: &'a Path,
    stem: &'a str,
    /// Title prefix (the scene's name in a composite report).
    prefix: &'a str,
}

impl Diagrams<'_> {
    /// Draws `panel` as `<stem>-<what>` and opens the section
    /// `<prefix>work against precision: <what_for>` with it.
    fn section(
        &self,
        what: &str,
        title: &str,
        panel: Panel,
        what_for: &str,
        caption: impl Into<String>,
    ) -> anyhow::Result<Section> {
        let fig = Figure::new(title, vec![panel]);
        let heading = format!("{}work against precision: {what_for}", self.prefix);
        plot::render_section(&fig, self.plots, &format!("{}-{what}", self.stem), heading, caption)
    }
}

/// MD against the reference and the theory.
fn md_section(d: &Diagrams, findings: &mut Vec<String>) -> anyhow::Result<Section> {
    let (wp, s, prefix) = (d.wp, d.s, d.prefix);
    let mut panel = Panel::new("run time (s, one core, summed over replicas)", "relative error of E(τ)", true, true);
    let mut rows = Vec::new();
    let mut orders = Vec::new();
    for (k, (engine, pts)) in wp.md_reference.iter().enumerate() {
        let color = PALETTE[k];
        let o = step_order(pts);
        orders.push((engine.clone(), o));
        let label = format!("{} vs converged reference ({})", super::engine_label(engine), order_text(o));
        let shape = if engine == "md" { Shape::Circle } else { Shape::Triangle };
        panel.series.push(
            Series::markers(label, color, pts.iter().map(|p| (p.wall_s, p.error)).collect(), shape, true).joined(),
        );
        let th = &wp.md_theory[k].1;
        panel.series.push(
            Series::markers(
                format!("{} vs J theory", super::engine_label(engine)),
                color,
                th.iter().map(|p| (p.wall_s, p.error)).collect(),
                shape,
                false,
            )
            .joined(),
        );
        for (p, t) in pts.iter().zip(th) {
            rows.push(vec![
                super::engine_label(engine).to_string(),
                format!("{}", p.setting),
                format!("{:.2}", p.wall_s),
                format!("{:.2e} ± {:.1e}", p.error, p.noise),
                format!("{:.2e} ± {:.1e}", t.error, t.noise),
            ]);
        }
    }
    // The statistical floor of the paired comparison.
    let floor = wp.md_reference.first().map(|(_, p)| {
        let v: Vec<f64> = p.iter().map(|q| q.noise).filter(|x| x.is_finite()).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    });
    if let Some(f) = floor.filter(|f| f.is_finite() && *f > 0.0) {
        let xs: Vec<f64> = wp.md_reference.iter().flat_map(|(_, p)| p.iter().map(|q| q.wall_s)).collect();
        let (x0, x1) = xs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        panel.series.push(Series::dashed(
            "statistical floor (mean SE of the paired difference)",
            PALETTE[6],
            vec![(x0, f), (x1, f)],
        ));
    }
    let mut sec = d.section(
        "md",
        "MD and LAMMPS: error of E(τ) against run time",
        panel,
        "MD step",
        format!(
            "Relative error of E at τ = {} (3D, N = {}, ν = {}, r = {}, τ_c(0) = {}, {} replicas, paired from the \
             same initial states) against the engine's run time, one point per steps_per_contact ∈ {:?}. Filled: \
             against a converged reference (hardsoft MD at {} steps per contact, {:.0} s; LAMMPS integrates the same \
             scheme, so the same reference serves it); open: against the third-order J solution. Order fitted to \
             the points above 3 standard errors, in dt.",
            s.md_tau,
            s.md_particles,
            s.volume_fraction,
            s.restitution,
            s.md_tau_c0,
            s.md_replicas,
            s.steps_per_contact,
            s.reference_steps_per_contact,
            wp.reference_wall_s
        ),
    )?;
    sec.table(&["engine", "steps per contact", "run time s", "error vs reference (± SE)", "error vs J (± SE)"], rows);
    sec.para(
        "Against the J theory the error does not fall below the difference between soft-sphere multi-contacts and \
         the TC model, a model error no step size removes; against the reference it falls with the step until the \
         chaotic divergence of trajectories (the statistical floor) hides it.",
    );
    if let Some((_, Some(o))) = orders.first() {
        findings.push(format!(
            "{prefix}MD step error of E(τ): fitted order {o:.2} in dt from the points above the statistical \
             floor{}.",
            if (o - 1.0).abs() > 0.5 {
                " (velocity Verlet with half-step damping is first order in the damping, which is weak at this \
                 restitution: at these coarse steps higher orders dominate; the binary-collision diagram shows \
                 the orders down to fine steps)"
            } else {
                " (velocity Verlet with half-step damping: first order in the damping term)"
            }
        ));
    }
    Ok(sec)
}

/// ED statistics.
fn ed_section(d: &Diagrams) -> anyhow::Result<Section> {
    let (wp, s) = (d.wp, d.s);
    let mut panel =
        Panel::new("run time (s, one core, summed over replicas)", "relative standard error of E(τ)", true, true);
    panel.series.push(
        Series::markers(
            format!("N grows ({} replicas), slope {}", s.ed_replicas_at_n, slope_text(&wp.ed_by_n)),
            PALETTE[0],
            wp.ed_by_n.iter().map(|p| (p.wall_s, p.error)).collect(),
            Shape::Circle,
            true,
        )
        .joined(),
    );
    panel.series.push(
        Series::markers(
            format!("replicas grow (N = {}), slope {}", s.ed_particles[0], slope_text(&wp.ed_by_replicas)),
            PALETTE[1],
            wp.ed_by_replicas.iter().map(|p| (p.wall_s, p.error)).collect(),
            Shape::Square,
            true,
        )
        .joined(),
    );
    let mut sec = d.section(
        "ed",
        "ED: statistical error against run time",
        panel,
        "ED statistics",
        format!(
            "Relative standard error of the replica mean of E at τ = {} (3D, ν = {}, r = {}, τ_c(0) = {}) against \
             the ED run time, one point per setting. A slope of −1/2 is the central-limit rate: error ∝ (work)^−1/2. \
             With few replicas the standard error itself is uncertain (2 replicas: one degree of freedom).",
            s.ed_tau, s.volume_fraction, s.restitution, s.ed_tau_c0
        ),
    )?;
    let mut rows = Vec::new();
    for (what, pts) in [("N", &wp.ed_by_n), ("replicas", &wp.ed_by_replicas)] {
        for p in pts {
            rows.push(vec![
                what.to_string(),
                format!("{}", p.setting),
                format!("{:.2}", p.wall_s),
                format!("{:.2e}", p.error),
            ]);
        }
    }
    sec.table(&["grows", "value", "run time s", "relative SE of E"], rows);
    Ok(sec)
}

/// Binary collision.
fn binary_section(d: &Diagrams) -> anyhow::Result<Section> {
    let wp = d.wp;
    let mut panel = Panel::new("step dt / t_c", "relative error", true, true);
    panel.legend_lower_right = true;
    let mut rows = Vec::new();
    for (k, (r, pts)) in wp.binary.iter().enumerate() {
        let o1 = log_slope(&pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
        let o2 = log_slope(&pts.iter().map(|p| (p.0, p.2)).collect::<Vec<_>>());
        let curves = [
            ("worst |r_eff/r − 1| over phases", o1, Shape::Circle, true, 1),
            ("dissipation |(1−r_eff²)/(1−r²) − 1|", o2, Shape::Square, false, 2),
        ];
        for (what, order, shape, filled, column) in curves {
            let order = order.map(|o| format!("{o:.2}")).unwrap_or("?".into());
            let points = pts.iter().map(|p| (p.0, if column == 1 { p.1 } else { p.2 })).collect();
            panel.series.push(
                Series::markers(format!("r = {r}: {what}, order {order}"), PALETTE[k], points, shape, filled).joined(),
            );
        }
        for p in pts {
            rows.push(vec![
                format!("{r}"),
                format!("{:.0}", 1.0 / p.0),
                format!("{:.2e}", p.1),
                format!("{:.2e}", p.2),
            ]);
        }
    }
    let mut sec = d.section(
        "binary",
        "Binary collision: restitution error against the step",
        panel,
        "binary collision",
        "Head-on binary collision of the soft spheres through the MD engine's own integrator, over 32 contact \
         phases (peak overlap ≈ 1 % of σ), against the step in units of t_c. Filled: worst restitution error over \
         phases; open: error of the mean dissipation 1 − r², the quantity that sets the cooling rate (at r = 0.99 \
         a restitution error δr changes it by about 100 δr). The run time of one collision is negligible.",
    )?;
    sec.table(&["r", "steps per contact", "worst |r_eff/r − 1|", "|(1−r_eff²)/(1−r²) − 1|"], rows);
    Ok(sec)
}

fn slope_text(p: &[Point]) -> String {
    log_slope(&p.iter().map(|q| (q.wall_s, q.error)).collect::<Vec<_>>())
        .map(|o| format!("{o:.2}"))
        .unwrap_or_else(|| "?".into())
}
