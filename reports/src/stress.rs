//! The stability matrix of `hardsoft validate --suite stress` in
//! a report: the table of rows (expected outcome, observed outcome, value,
//! bound, reason) and a heat map of rows against outcome — pass with its
//! measured error (shaded by error over bound), clear refusal, failure.

use super::html::Section;
use super::plot::{font, render_drawing, Drawing};
use anyhow::Context;
use hardsoft_series::checks::{GateResult, GateSummary, StressDetail};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A folder written by `hardsoft validate --suite stress`: its summary's
/// rows carry the expected and observed outcome.
pub fn is_stress_dir(p: &Path) -> bool {
    let Ok(summary) = GateSummary::read(p) else { return false };
    !summary.gates.is_empty() && summary.gates.iter().all(|g| detail(g).is_some())
}

/// A stress row's expected and observed outcome.
fn detail(g: &GateResult) -> Option<StressDetail> {
    serde_json::from_value(g.detail.clone()).ok()
}

/// Where a row falls.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Column {
    /// Ran, as expected; value over bound.
    Pass(f64),
    Refusal,
    Failure,
}

struct Row {
    id: String,
    column: Column,
}

struct HeatMap {
    rows: Vec<Row>,
}

const LEFT: i32 = 330;
const CELL_W: i32 = 200;
const CELL_H: i32 = 22;
const TOP: i32 = 70;

impl Drawing for HeatMap {
    fn size(&self) -> (u32, u32) {
        ((LEFT + 3 * CELL_W + 40) as u32, (TOP + CELL_H * self.rows.len() as i32 + 70) as u32)
    }

    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("{e}");
        root.fill(&WHITE).map_err(e)?;
        let title = font(20.0);
        root.draw_text("Stability matrix: each row's outcome", &title.into_text_style(root), (20, 15)).map_err(e)?;
        let label = font(14.0).into_text_style(root);
        for (k, name) in ["pass (error / bound)", "clear refusal", "failure"].iter().enumerate() {
            root.draw_text(name, &label, (LEFT + k as i32 * CELL_W + 10, TOP - 22)).map_err(e)?;
        }
        for (i, r) in self.rows.iter().enumerate() {
            let y = TOP + i as i32 * CELL_H;
            root.draw_text(&r.id, &font(13.0).into_text_style(root), (10, y + 4)).map_err(e)?;
            for k in 0..3 {
                let x = LEFT + k * CELL_W;
                root.draw(&Rectangle::new([(x, y), (x + CELL_W, y + CELL_H)], RGBColor(225, 225, 225).stroke_width(1)))
                    .map_err(e)?;
            }
            let (k, color, text) = match r.column {
                // Green, darker as the error approaches its bound.
                Column::Pass(q) => {
                    let q = q.clamp(0.0, 1.0);
                    let shade = (200.0 - 120.0 * q) as u8;
                    (0, RGBColor(shade / 2, shade + 40, shade / 2), format!("{:.0} % of bound", 100.0 * q))
                }
                Column::Refusal => (1, RGBColor(90, 140, 220), "refused as expected".to_string()),
                Column::Failure => (2, RGBColor(215, 50, 50), "FAILED".to_string()),
            };
            let x = LEFT + k * CELL_W;
            root.draw(&Rectangle::new([(x + 1, y + 1), (x + CELL_W - 1, y + CELL_H - 1)], color.filled()))
                .map_err(e)?;
            root.draw_text(&text, &font(12.0).into_text_style(root).color(&WHITE), (x + 8, y + 5)).map_err(e)?;
        }
        let foot = TOP + CELL_H * self.rows.len() as i32 + 20;
        root.draw_text(
            "A pass is shaded by its measured error over the row's bound (darker: closer to the bound).",
            &font(13.0).into_text_style(root),
            (10, foot),
        )
        .map_err(e)?;
        Ok(())
    }
}

pub fn sections(dir: &Path, plots: &Path, findings: &mut Vec<String>) -> anyhow::Result<Vec<Section>> {
    let summary = GateSummary::read(dir)?;
    let mut rows = Vec::new();
    let mut table = Vec::new();
    for g in &summary.gates {
        let d = detail(g).with_context(|| format!("stress row {} has no expected and observed outcome", g.id))?;
        let expected = d.expected.as_str();
        let (value, bound) = (g.value, g.tolerance);
        let column = match (g.passed, expected == "pass") {
            (false, _) => Column::Failure,
            (true, true) => Column::Pass(if bound > 0.0 { value / bound } else { 0.0 }),
            (true, false) => Column::Refusal,
        };
        rows.push(Row { id: g.id.clone(), column });
        table.push(vec![
            g.id.clone(),
            d.engine.clone(),
            g.metric.clone(),
            expected.to_string(),
            d.observed.clone(),
            if expected == "pass" { format!("{value:.3e}") } else { "—".into() },
            if expected == "pass" { format!("{bound:.3e}") } else { "—".into() },
            g.reason.clone(),
            format!("{:.1}", g.wall_s),
            if g.passed { "PASS".into() } else { "FAIL".into() },
        ]);
    }
    let failed = rows.iter().filter(|r| r.column == Column::Failure).count();
    let refused = rows.iter().filter(|r| r.column == Column::Refusal).count();
    let stem = "stress-matrix";
    render_drawing(&HeatMap { rows }, plots, stem)?;
    let mut s = Section::new("Stability matrix (hardsoft validate --suite stress)");
    s.para(format!(
        "{} rows: {} ran with their measured error inside the bound, {refused} were refused as they must be, \
         {failed} failed. Each row runs on its own thread with a {} s limit; a row that does not finish is a \
         failure, not a hang.",
        table.len(),
        table.len() - failed - refused,
        hardsoft_series::checks::STRESS_ROW_SECONDS
    ));
    s.figure(stem, "Rows against outcome: pass (shaded by error over bound), clear refusal, failure.");
    s.table(
        &["row", "engine", "metric", "expected", "observed", "value", "bound", "reason", "wall s", "result"],
        table,
    );
    findings.push(format!(
        "Stability matrix: {failed} of {} rows failed ({refused} refused as expected).",
        summary.gates.len()
    ));
    Ok(vec![s])
}
