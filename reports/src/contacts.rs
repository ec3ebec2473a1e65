//! "Why the two models differ": the contact statistics of ED and MD side
//! by side (`[observe] contacts`, `contacts-<engine>.csv`). ED's time Δt
//! between a particle's collisions, in units of the TC contact time, shows
//! how often the TC rule of Sec. 2.4 of the paper fires (Δt < t_c); MD's
//! contact durations show how long soft contacts really last (binary: t_c;
//! with a third particle: longer), and MD's time between a particle's
//! contact openings is the soft counterpart of ED's Δt.

use crate::html::Section;
use crate::plot::{render, Figure, Panel, Series, Shape, GREY, PALETTE};
use hardsoft_series::folder::{contacts_file, CONTACTS_PER_PARTICLE, CONTACT_DURATION, INTERCOLLISION_TIME};
use hardsoft_series::Table;
use serde_json::Value;
use std::path::Path;

/// The bins of one quantity: `(lo, hi, count)`.
type Bins = Vec<(f64, f64, u64)>;

fn bins(table: &Table, quantity: &str) -> Bins {
    let num = |c: &hardsoft_series::Cell| c.as_f64().unwrap_or(f64::NAN);
    table
        .rows
        .iter()
        .filter(|r| r.first().is_some_and(|q| q.to_string() == quantity) && r.len() == 4)
        .map(|r| (num(&r[1]), num(&r[2]), num(&r[3]) as u64))
        .collect()
}

/// The probability density per unit of `ln x` at each bin's geometric
/// centre: the count over the total and the bin's width in `ln x` (the
/// area under the curve on a log axis is 1). The under- and overflow bins
/// have no finite width and are left out, as are empty bins (log axis).
fn log_density(b: &Bins) -> Vec<(f64, f64)> {
    let total: u64 = b.iter().map(|t| t.2).sum();
    b.iter()
        .filter(|&&(lo, hi, k)| lo > 0.0 && hi.is_finite() && k > 0)
        .map(|&(lo, hi, k)| ((lo * hi).sqrt(), k as f64 / (total as f64 * (hi / lo).ln())))
        .collect()
}

/// The bin holding the median, as `[lo, hi)`.
fn median_bin(b: &Bins) -> Option<(f64, f64)> {
    let total: u64 = b.iter().map(|t| t.2).sum();
    let mut below = 0;
    b.iter()
        .find(|t| {
            below += t.2;
            total > 0 && 2 * below >= total
        })
        .map(|t| (t.0, t.1))
}

/// `summary.json`'s `contacts` figures of `engine` in `dir`, if any.
fn figures(dir: &Path, engine: &str) -> Option<Value> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    let f = v.get("engines")?.get(engine)?.get("contacts")?.clone();
    Some(f)
}

fn show(v: Option<f64>, digits: usize) -> String {
    v.filter(|x| x.is_finite()).map_or("–".into(), |x| format!("{x:.digits$}"))
}

/// The section for the run folder (or sweep case) `dir` holding
/// `contacts-ed.csv` and `contacts-md.csv`, its figure written into
/// `plots`; `None` when either file is absent.
pub fn contacts_section(dir: &Path, plots: &Path) -> anyhow::Result<Option<Section>> {
    let (ed_file, md_file) = (dir.join(contacts_file("ed")), dir.join(contacts_file("md")));
    if !ed_file.exists() || !md_file.exists() {
        return Ok(None);
    }
    let (ed, md) = (Table::read(&ed_file)?, Table::read(&md_file)?);
    let ed_dt = bins(&ed, INTERCOLLISION_TIME);
    let md_dur = bins(&md, CONTACT_DURATION);
    let md_dt = bins(&md, INTERCOLLISION_TIME);
    let numbers = bins(&md, CONTACTS_PER_PARTICLE);
    let (ed_fig, md_fig) = (figures(dir, "ed"), figures(dir, "md"));
    let unit = |f: &Option<Value>| f.as_ref().and_then(|f| f.get("unit")?.as_f64());

    let mut p = Panel::new("time / t_c", "probability density per unit ln(time / t_c)", true, true);
    let curves = [
        ("ED: time between a particle's collisions", &ed_dt, Shape::Circle, true),
        ("MD: contact duration", &md_dur, Shape::Square, true),
        ("MD: time between a particle's contact openings", &md_dt, Shape::Triangle, false),
    ];
    for (k, (label, b, shape, filled)) in curves.into_iter().enumerate() {
        p.series.push(Series::markers(label, PALETTE[k], log_density(b), shape, filled).joined());
    }
    let densities: Vec<f64> = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)).collect();
    let (lo, hi) = densities.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
    if lo.is_finite() {
        p.series.push(Series::dashed("1 t_c (TC window; binary soft contact)", GREY, vec![(1.0, lo), (1.0, hi)]));
    }
    p.legend_upper_left = true;
    let stem = "contacts-ed-md";
    render(&Figure::new("Contact statistics: ED against MD", vec![p]), plots, stem)?;

    let mut s = Section::new("Why the two models differ: contact statistics");
    s.para(format!(
        "From the same initial state: ED counts the time between a particle's successive collisions in units of \
         its TC contact time t_c ({}); a collision is made elastic by the TC rule when either partner's time is \
         below t_c (Sec. 2.4 of the paper). MD counts how long each contact lasts and the time between a \
         particle's successive contact openings in units of its t_c ({}). A binary soft contact lasts t_c \
         (slightly less when oblique); a longer one had a third particle in it.",
        show(unit(&ed_fig), 4),
        show(unit(&md_fig), 4),
    ));
    s.figure(
        stem,
        "Probability densities per unit ln(time/t_c) on log axes (10 bins per decade, centred on the decades); \
         the dashed line marks 1 t_c.",
    );
    let fig = |f: &Option<Value>, q: &str, key: &str| f.as_ref().and_then(|f| f.get(q)?.get(key)?.as_f64());
    let row = |what: &str, b: &Bins, f: &Option<Value>, q: &str| {
        let median = median_bin(b).map_or("–".into(), |(lo, hi)| format!("[{lo:.3}, {hi:.3})"));
        vec![
            what.to_string(),
            b.iter().map(|t| t.2).sum::<u64>().to_string(),
            show(fig(f, q, "mean_over_tc"), 3),
            median,
            show(fig(f, q, "share_below_1_tc"), 4),
            show(fig(f, q, "share_above_1.1_tc"), 4),
        ]
    };
    s.table(
        &["quantity", "count", "mean / t_c", "median bin / t_c", "share < 1 t_c", "share > 1.1 t_c"],
        vec![
            row("ED: time between collisions", &ed_dt, &ed_fig, INTERCOLLISION_TIME),
            row("MD: contact duration", &md_dur, &md_fig, CONTACT_DURATION),
            row("MD: time between openings", &md_dt, &md_fig, INTERCOLLISION_TIME),
        ],
    );
    let total: u64 = numbers.iter().map(|t| t.2).sum();
    let share = |k: usize| numbers.get(k).filter(|_| total > 0).map(|t| t.2 as f64 / total as f64);
    let tc = fig(&ed_fig, "tc_elastic", "share");
    s.para(format!(
        "Collisions the TC rule made elastic (ED): {}. MD particles in 0, 1, 2 and ≥ 3 contacts at the sample \
         times: {}, {}, {}, {} (the last two together are md.csv's multi_contact_fraction).",
        show(tc, 4),
        show(share(0), 4),
        show(share(1), 4),
        show(share(2), 4),
        show(share(3), 4),
    ));
    Ok(Some(s))
}

/// The contact statistics of the first point of the calibration in `cal`
/// that has a `contacts-tau_c0-…` run (`[calibrate] contacts`), naming its
/// folder relative to `root`.
pub fn first_in_calibration(
    cal: &Path,
    root: &Path,
    plots: &Path,
    prefer: Option<&str>,
) -> anyhow::Result<Option<Section>> {
    let sorted = |d: &Path| -> Vec<std::path::PathBuf> {
        let mut v: Vec<_> = std::fs::read_dir(d).into_iter().flatten().flatten().map(|e| e.path()).collect();
        v.sort();
        v
    };
    // The preferred point (the scene's own) first; a run a guard stopped
    // has statistics of a few steps only and is passed over.
    let mut points: Vec<_> = sorted(cal).into_iter().filter(|p| p.is_dir()).collect();
    points.sort_by_key(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()).as_deref() != prefer);
    let finished = |d: &Path| hardsoft_series::read_summary(d).is_ok_and(|s| s.status().is_ok());
    for point in points {
        let runs = sorted(&point);
        for c in runs
            .iter()
            .filter(|c| c.file_name().is_some_and(|n| n.to_string_lossy().starts_with("contacts-")) && finished(c))
        {
            if let Some(mut s) = contacts_section(c, plots)? {
                s.para(format!("(From {}.)", c.strip_prefix(root).unwrap_or(c).display()));
                return Ok(Some(s));
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hardsoft_series::Cell;

    fn file(rows: &[(&str, f64, f64, u64)]) -> Table {
        let mut t = Table::new(&hardsoft_series::folder::CONTACTS_COLUMNS);
        for &(q, lo, hi, k) in rows {
            t.push(vec![Cell::from(q), Cell::from(lo), Cell::from(hi), Cell::from(k)]);
        }
        t
    }

    #[test]
    fn the_section_needs_both_files_and_draws_densities() {
        let dir = tempfile::tempdir().unwrap();
        let plots = dir.path().join("plots");
        assert!(contacts_section(dir.path(), &plots).unwrap().is_none());
        let e = 10f64.powf(0.05);
        file(&[(INTERCOLLISION_TIME, 0.0, 0.5, 1), (INTERCOLLISION_TIME, 0.5, 2.0, 3)])
            .write(&dir.path().join("contacts-ed.csv"))
            .unwrap();
        assert!(contacts_section(dir.path(), &plots).unwrap().is_none(), "MD missing");
        file(&[
            (CONTACT_DURATION, 1.0 / e, e, 9),
            (CONTACT_DURATION, e, e * e, 1),
            (INTERCOLLISION_TIME, 10.0, 20.0, 4),
            (CONTACTS_PER_PARTICLE, 0.0, 1.0, 90),
            (CONTACTS_PER_PARTICLE, 3.0, f64::INFINITY, 10),
        ])
        .write(&dir.path().join("contacts-md.csv"))
        .unwrap();
        let s = contacts_section(dir.path(), &plots).unwrap().expect("both files");
        assert!(plots.join("contacts-ed-md.png").exists() && plots.join("contacts-ed-md.svg").exists());
        assert!(!s.blocks.is_empty());
        // The density integrates to the share in finite bins: 3/4 here.
        let d = log_density(&bins(&Table::read(&dir.path().join("contacts-ed.csv")).unwrap(), INTERCOLLISION_TIME));
        assert_eq!(d.len(), 1);
        assert!((d[0].1 * 4f64.ln() - 0.75).abs() < 1e-12);
        let md = Table::read(&dir.path().join("contacts-md.csv")).unwrap();
        let (lo, hi) = median_bin(&bins(&md, CONTACT_DURATION)).unwrap();
        assert!(lo < 1.0 && 1.0 < hi);
    }
}
