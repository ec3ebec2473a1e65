//! The table of the J expansion's error against N (docs/physics.md): reads
//! finished run folders of the TC scene (3D, ν = 0.25, r = 0.99, to
//! τ = 100) and prints, per τ_c(0) and N, the window means of
//! `E_ED/E_J − 1` and the largest deviation with its bootstrap error, as a
//! Markdown table and as the rows of `jcheck_measured.rs`.
//!
//! `cargo run --release -p hardsoft-checks --example j_table -- FOLDER...`

use anyhow::Context;
use hardsoft_checks::jcheck::{self, WINDOWS};
use hardsoft_checks::theory::{JSolution, Psi};
use hardsoft_series::Series;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let mut rust = Vec::new();
    println!(
        "| τ_c(0) | N | replicas | 0.2 ≤ τ ≤ 1: % | 1 ≤ τ ≤ 10: % | 10 ≤ τ ≤ 100: % | σ√N (peak): % | largest, τ ≤ 10: % | \
         largest, τ ≤ 100: % |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for dir in std::env::args().skip(1) {
        let dir = Path::new(&dir);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).context("summary.json")?)?;
        for case in summary["cases"].as_array().context("cases")? {
            let n = case["particles"].as_u64().context("particles")? as usize;
            let m = case["replicas"].as_u64().context("replicas")? as usize;
            let name = case["case"].as_str().context("case")?;
            let tc: f64 = name.strip_prefix("tau_c0=").context("a case of [ed] tau_c0")?.parse()?;
            let base = dir.join(name);
            let j = JSolution::solve(tc, Psi::ThirdOrder, 100.0)?;
            let reps: Vec<(Vec<f64>, Vec<f64>)> = (0..m)
                .map(|k| {
                    let f = if m == 1 { base.join("ed.csv") } else { base.join(format!("replicas/{k}/ed.csv")) };
                    let s = Series::read(&f)?;
                    Ok(jcheck::deviations(s.col("tau")?, s.col("E")?, &j))
                })
                .collect::<anyhow::Result<_>>()?;
            let mut row = vec![format!("{tc}"), n.to_string(), m.to_string()];
            let mut peak_sd = f64::NAN;
            for w in WINDOWS {
                let s = jcheck::window_stat(&reps, w).context("a window is not covered")?;
                row.push(format!("{:+.3} ± {:.3}", 100.0 * s.mean, 100.0 * s.se));
                if w.name == "peak" {
                    peak_sd = s.sd;
                }
                rust.push((tc, w.lo, n, format!(
                    "    Point {{ tau_c0: {tc:?}, window: \"{}\", particles: {n}, replicas: {m}, mean: {:e}, se: {:e}, sd: {:e} }},",
                    w.name, s.mean, s.se, s.sd
                )));
            }
            row.push(format!("{:.2}", 100.0 * peak_sd * (n as f64).sqrt()));
            for hi in [10.0, 100.0] {
                let x = jcheck::max_deviation(&reps, hi, 1000).context("max")?;
                row.push(format!("{:+.3} ± {:.3} at τ = {:.2}", 100.0 * x.value, 100.0 * x.se_bootstrap, x.at_tau));
            }
            println!("| {} |", row.join(" | "));
        }
    }
    // By τ_c(0), window and N.
    rust.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
    let rows: Vec<String> = rust.into_iter().map(|r| r.3).collect();
    println!("\npub const MEASURED: &[Point] = &[\n{}\n];", rows.join("\n"));
    // The fits of the table compiled in (jcheck_measured.rs).
    println!("\n| τ_c(0) | window | a: % | b: % · N | χ²/(n − 2) | σ√N at N = 500, 16000: % | d ln(σ√N)/d ln N |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    let mut tcs: Vec<f64> = jcheck::MEASURED.iter().map(|p| p.tau_c0).collect();
    tcs.sort_by(f64::total_cmp);
    tcs.dedup();
    for tc in tcs {
        for w in WINDOWS {
            let Some(f) = jcheck::Fit::of(tc, w) else { continue };
            let s = |n: f64| 100.0 * (f.c + f.d * n.ln()).exp();
            println!(
                "| {tc} | {} ≤ τ ≤ {} | {:+.3} ± {:.3} | {:+.0} ± {:.0} | {:.2} | {:.1}, {:.1} | {:+.3} |",
                w.lo,
                w.hi,
                100.0 * f.a,
                100.0 * f.var_a.sqrt(),
                100.0 * f.b,
                100.0 * f.var_b.sqrt(),
                f.chi2_reduced,
                s(500.0),
                s(16000.0),
                f.d
            );
        }
    }
    Ok(())
}
