//! Plots for the reports: a figure is one or more stacked panels (a main
//! panel and the residuals below it), each with linear or log axes, lines,
//! open/filled markers and confidence bands. Every figure is written as PNG
//! and SVG from the same drawing code; the font is DejaVu Sans, embedded in
//! the binary, so no font package is needed.

use crate::html::Section;
use anyhow::{anyhow, Context};
use plotters::coord::ranged1d::{KeyPointHint, KeyPointWeight, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;
use std::sync::Once;

/// The font family name the figures use; registered from embedded bytes.
pub const FONT: &str = "sans-serif";

/// Registers DejaVu Sans as [`FONT`] (once per process), for every picture
/// this crate draws.
pub fn register_fonts() -> anyhow::Result<()> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| anyhow!("the embedded DejaVu Sans font does not load"));
    });
    result
}

/// One axis: linear or log10, over `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
}

impl Axis {
    fn t(&self, v: f64) -> f64 {
        if self.log {
            v.log10()
        } else {
            v
        }
    }
}

fn nice_step(span: f64, max_points: usize) -> f64 {
    let raw = span / max_points.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 2.5, 5.0, 10.0] {
        if m * mag >= raw {
            return m * mag;
        }
    }
    10.0 * mag
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = (self.t(self.lo), self.t(self.hi));
        let f = (self.t(*value) - a) / (b - a);
        let px = limit.0 as f64 + f * (limit.1 - limit.0) as f64;
        px.clamp(-1e6, 1e6).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        let max = hint.max_num_points().max(2);
        let inside = |v: &f64| *v >= self.lo * (1.0 - 1e-12) && *v <= self.hi * (1.0 + 1e-12);
        if self.log {
            let (d0, d1) = (self.lo.log10().floor() as i32, self.hi.log10().ceil() as i32);
            let decades = (d1 - d0).max(1) as usize;
            // Labelled points by the span actually shown, in decades.
            let span = (self.hi / self.lo).log10();
            let mults: &[f64] = match hint.weight() {
                KeyPointWeight::Bold if span > 3.0 => &[1.0],
                KeyPointWeight::Bold if span > 1.5 => &[1.0, 2.0, 5.0],
                KeyPointWeight::Bold if span > 0.7 => &[1.0, 2.0, 3.0, 5.0],
                KeyPointWeight::Bold => &[1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0],
                KeyPointWeight::Any => &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
            };
            let decades = if span > 3.0 { decades } else { 1 };
            let stride = decades.div_ceil(max).max(1) as i32;
            let mut v = Vec::new();
            for d in (d0..=d1).filter(|d| (d - d0) % stride == 0) {
                for m in mults {
                    v.push(m * 10f64.powi(d));
                }
            }
            v.retain(inside);
            v
        } else {
            let step = nice_step(self.hi - self.lo, max);
            let mut v = Vec::new();
            let mut x = (self.lo / step).ceil() * step;
            while x <= self.hi + 1e-9 * step {
                v.push(if x.abs() < 1e-12 * step { 0.0 } else { x });
                x += step;
            }
            v
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format(v: &f64) -> String {
        tick_label(*v)
    }
    fn format_ext(&self, v: &f64) -> String {
        tick_label(*v)
    }
}

/// Short tick labels: 0.01, 0.5, 10, 1e-5, 2e+04.
pub fn tick_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        let s = format!("{v:.0e}");
        return s.replace("e-0", "e-").replace("e0", "e");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Circle,
    Triangle,
    Square,
    Diamond,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Style {
    Line,
    Dashed,
    Markers {
        shape: Shape,
        filled: bool,
    },
    /// Lower and upper bounds at each x (the points give x and the centre).
    Band {
        lo: Vec<f64>,
        hi: Vec<f64>,
    },
    /// Line through markers.
    LineMarkers {
        shape: Shape,
        filled: bool,
    },
}

#[derive(Clone, Debug)]
pub struct Series {
    pub label: Option<String>,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
}

impl Series {
    pub fn line(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series { label: Some(label.into()), color, points, style: Style::Line }
    }
    pub fn dashed(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series { label: Some(label.into()), color, points, style: Style::Dashed }
    }
    pub fn markers(
        label: impl Into<String>,
        color: RGBColor,
        pts: Vec<(f64, f64)>,
        shape: Shape,
        filled: bool,
    ) -> Self {
        Series { label: Some(label.into()), color, points: pts, style: Style::Markers { shape, filled } }
    }
    /// The markers joined by a line.
    pub fn joined(mut self) -> Self {
        if let Style::Markers { shape, filled } = self.style {
            self.style = Style::LineMarkers { shape, filled };
        }
        self
    }
    /// A confidence band: `(x, lo, hi)` triples; no legend entry.
    pub fn band(color: RGBColor, xlh: &[(f64, f64, f64)]) -> Self {
        Series {
            label: None,
            color,
            points: xlh.iter().map(|&(x, l, h)| (x, 0.5 * (l + h))).collect(),
            style: Style::Band { lo: xlh.iter().map(|t| t.1).collect(), hi: xlh.iter().map(|t| t.2).collect() },
        }
    }
    pub fn unlabelled(mut self) -> Self {
        self.label = None;
        self
    }
}

#[derive(Clone, Debug)]
pub struct Panel {
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub series: Vec<Series>,
    /// Fixed y range instead of the data's.
    pub y_range: Option<(f64, f64)>,
    /// Fixed x range instead of the data's.
    pub x_range: Option<(f64, f64)>,
    /// Relative height in the figure.
    pub weight: u32,
    pub legend: bool,
    /// Legend in the upper left corner instead of the upper right.
    pub legend_upper_left: bool,
    /// Legend in the lower right corner (wins over `legend_upper_left`).
    pub legend_lower_right: bool,
}

impl Panel {
    pub fn new(x_label: &str, y_label: &str, x_log: bool, y_log: bool) -> Self {
        Panel {
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_log,
            y_log,
            series: Vec::new(),
            y_range: None,
            x_range: None,
            weight: 3,
            legend: true,
            legend_upper_left: false,
            legend_lower_right: false,
        }
    }

    /// The data range of one axis, padded; positive values only on a log axis.
    fn auto_range(&self, pick: impl Fn(&Series) -> Vec<f64>, log: bool) -> (f64, f64) {
        let vals: Vec<f64> =
            self.series.iter().flat_map(&pick).filter(|v| v.is_finite() && (!log || *v > 0.0)).collect();
        let (mut lo, mut hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        if !lo.is_finite() {
            return if log { (0.1, 10.0) } else { (0.0, 1.0) };
        }
        if log {
            if hi / lo < 1.0001 {
                (lo, hi) = (lo / 1.5, hi * 1.5);
            }
            let f = (hi / lo).powf(0.04);
            (lo / f, hi * f)
        } else {
            if hi - lo < 1e-12 * hi.abs().max(1e-300) {
                let d = if hi == 0.0 { 1.0 } else { 0.05 * hi.abs() };
                (lo, hi) = (lo - d, hi + d);
            }
            let d = 0.05 * (hi - lo);
            (lo - d, hi + d)
        }
    }

    fn axes(&self) -> (Axis, Axis) {
        let (x0, x1) =
            self.x_range.unwrap_or_else(|| self.auto_range(|s| s.points.iter().map(|p| p.0).collect(), self.x_log));
        let (y0, y1) = self.y_range.unwrap_or_else(|| {
            self.auto_range(
                |s| {
                    let mut v: Vec<f64> = s.points.iter().map(|p| p.1).collect();
                    if let Style::Band { lo, hi } = &s.style {
                        v.extend(lo);
                        v.extend(hi);
                    }
                    v
                },
                self.y_log,
            )
        });
        (Axis { lo: x0, hi: x1, log: self.x_log }, Axis { lo: y0, hi: y1, log: self.y_log })
    }
}

#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
    pub width: u32,
    pub height: u32,
}

impl Figure {
    pub fn new(title: impl Into<String>, panels: Vec<Panel>) -> Self {
        let h: u32 = panels.iter().map(|p| p.weight).sum::<u32>() * 150 + 60;
        Figure { title: title.into(), panels, width: 960, height: h.max(420) }
    }
}

/// Anything drawn into both a PNG and an SVG of one size.
pub trait Drawing {
    fn size(&self) -> (u32, u32);
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

impl Drawing for Figure {
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw(self, root)
    }
}

/// Writes `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
pub fn render(fig: &Figure, dir: &Path, stem: &str) -> anyhow::Result<()> {
    render_drawing(fig, dir, stem)
}

/// [`render`]s `fig` and opens a section titled `title` with it.
pub fn render_section(
    fig: &Figure,
    dir: &Path,
    stem: &str,
    title: impl Into<String>,
    caption: impl Into<String>,
) -> anyhow::Result<Section> {
    render(fig, dir, stem)?;
    let mut s = Section::new(title);
    s.figure(stem, caption);
    Ok(s)
}

/// [`render`] for any [`Drawing`], with the embedded font registered.
pub fn render_drawing<T: Drawing>(d: &T, dir: &Path, stem: &str) -> anyhow::Result<()> {
    register_fonts()?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // Both files are written atomically: PNG through a temporary file (the
    // encoder picks the format by the extension), SVG from memory.
    let png = dir.join(format!("{stem}.png"));
    let tmp = dir.join(format!(".{stem}.{}.tmp.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, d.size()).into_drawing_area();
        d.draw_on(&root).with_context(|| format!("drawing {stem}.png"))?;
        root.present().map_err(|e| anyhow!("writing {}: {e}", tmp.display()))?;
    }
    std::fs::rename(&tmp, &png).with_context(|| format!("cannot write {}", png.display()))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, d.size()).into_drawing_area();
        d.draw_on(&root).with_context(|| format!("drawing {stem}.svg"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    hardsoft_series::output::write_atomic(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
    Ok(())
}

/// The font the figures use, for drawings outside this module.
pub fn font(size: f64) -> plotters::style::FontDesc<'static> {
    (FONT, size).into_font()
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("{e}")
}

fn draw<DB: DrawingBackend>(fig: &Figure, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(&fig.title, (FONT, 22)).map_err(err)?;
    let total: u32 = fig.panels.iter().map(|p| p.weight).sum();
    let (_, h) = root.dim_in_pixel();
    let mut rest = root.clone();
    for (k, panel) in fig.panels.iter().enumerate() {
        let area = if k + 1 == fig.panels.len() {
            rest.clone()
        } else {
            let px = (h as f64 * panel.weight as f64 / total as f64).round() as u32;
            let (a, b) = rest.split_vertically(px);
            rest = b;
            a
        };
        draw_panel(panel, &area)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(panel: &Panel, area: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (xa, ya) = panel.axes();
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_right(24)
        .x_label_area_size(44)
        .y_label_area_size(78)
        .build_cartesian_2d(xa, ya)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .max_light_lines(4)
        .x_labels(10)
        .y_labels(8)
        .draw()
        .map_err(err)?;
    let xin = |x: f64| x.is_finite() && (!xa.log || x > 0.0) && x >= xa.lo && x <= xa.hi;
    let yin = |y: f64| y.is_finite() && (!ya.log || y > 0.0);
    let clampy = |y: f64| y.clamp(ya.lo, ya.hi);
    for s in &panel.series {
        let c = s.color;
        let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|&(x, y)| xin(x) && yin(y)).collect();
        match &s.style {
            Style::Band { lo, hi } => {
                let mut poly: Vec<(f64, f64)> = Vec::new();
                let idx: Vec<usize> =
                    (0..s.points.len()).filter(|&k| xin(s.points[k].0) && yin(lo[k]) && yin(hi[k])).collect();
                poly.extend(idx.iter().map(|&k| (s.points[k].0, clampy(hi[k]))));
                poly.extend(idx.iter().rev().map(|&k| (s.points[k].0, clampy(lo[k]))));
                if poly.len() >= 3 {
                    chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled()))).map_err(err)?;
                }
            }
            Style::Line | Style::Dashed => {
                let style = c.stroke_width(2);
                let anno = if matches!(s.style, Style::Line) {
                    chart.draw_series(LineSeries::new(pts.iter().map(|&(x, y)| (x, clampy(y))), style)).map_err(err)?
                } else {
                    chart
                        .draw_series(DashedLineSeries::new(pts.iter().map(|&(x, y)| (x, clampy(y))), 8, 5, style))
                        .map_err(err)?
                };
                if let Some(l) = &s.label {
                    let dashed = matches!(s.style, Style::Dashed);
                    anno.label(l.as_str()).legend(move |(x, y)| {
                        let w = if dashed { 8 } else { 20 };
                        PathElement::new(vec![(x, y), (x + w, y)], c.stroke_width(2))
                    });
                }
            }
            Style::Markers { shape, filled } | Style::LineMarkers { shape, filled } => {
                if matches!(s.style, Style::LineMarkers { .. }) {
                    chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(1))).map_err(err)?;
                }
                let st = shape_style(c, *filled);
                let inside: Vec<(f64, f64)> = pts.iter().copied().filter(|&(_, y)| y >= ya.lo && y <= ya.hi).collect();
                // One arm per shape: each element type is drawn by its own series.
                macro_rules! markers {
                    ($make:expr) => {{
                        let anno = chart.draw_series(inside.iter().map(|&p| $make(p))).map_err(err)?;
                        if let Some(l) = &s.label {
                            anno.label(l.as_str()).legend(move |(x, y)| $make((x + 10, y)));
                        }
                    }};
                }
                match shape {
                    Shape::Circle => markers!(|p| Circle::new(p, 4, st)),
                    Shape::Triangle => markers!(|p| TriangleMarker::new(p, 5, st)),
                    Shape::Square => markers!(|p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], st)),
                    Shape::Diamond => {
                        markers!(|p| EmptyElement::at(p) + Polygon::new(vec![(0, -5), (5, 0), (0, 5), (-5, 0)], st))
                    }
                }
            }
        }
    }
    if panel.legend && panel.series.iter().any(|s| s.label.is_some()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FONT, 14))
            .position(if panel.legend_lower_right {
                SeriesLabelPosition::LowerRight
            } else if panel.legend_upper_left {
                SeriesLabelPosition::UpperLeft
            } else {
                SeriesLabelPosition::UpperRight
            })
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

fn shape_style(c: RGBColor, filled: bool) -> ShapeStyle {
    if filled {
        c.filled()
    } else {
        c.stroke_width(2)
    }
}

/// Colours for series, in order (colour-blind-safe Okabe–Ito).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(0, 0, 0),
];

pub const BLACK_: RGBColor = RGBColor(0, 0, 0);
pub const GREY: RGBColor = RGBColor(110, 110, 110);

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::coord::ranged1d::BoldPoints;

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(0.0), "0");
        assert_eq!(tick_label(0.5), "0.5");
        assert_eq!(tick_label(10.0), "10");
        assert_eq!(tick_label(1e-5), "1e-5");
    }

    #[test]
    fn log_axis_labels_decades_or_finer_steps_inside_the_range() {
        let wide = Axis { lo: 1e-4, hi: 10.0, log: true };
        let k = wide.key_points(BoldPoints(10));
        assert_eq!(k.len(), 6, "{k:?}");
        let narrow = Axis { lo: 0.25, hi: 1.0, log: true };
        let k = narrow.key_points(BoldPoints(10));
        assert!(k.len() >= 3 && k.iter().all(|&v| (0.25..=1.0).contains(&v)), "{k:?}");
        let lin = Axis { lo: -0.3, hi: 0.05, log: false };
        assert!(lin.key_points(BoldPoints(8)).contains(&0.0));
        assert_eq!(lin.map(&-0.3, (0, 100)), 0);
        assert_eq!(lin.map(&0.05, (0, 100)), 100);
    }
}
