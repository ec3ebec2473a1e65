//! Snapshot pictures (Figs. 3 and 5 of the paper), drawn for the runner
//! when a run writes its snapshots: particles drawn as disks
//! coloured by their collision rate over the window before the snapshot,
//! on a logarithmic colour scale with a colour bar, the whole box or a
//! zoomed sub-box. PNG through plotters' bitmap backend, text in DejaVu
//! Sans registered from embedded bytes (no system fonts needed).
//!
//! A 3D snapshot is drawn as a slab a few diameters thick about the box's
//! mid-plane, seen along z: the spheres whose centres lie in the slab,
//! nearer ones over farther ones (the extended XYZ holds the whole box).

use anyhow::Context;
use hardsoft_core::xyz::Snapshot;
use plotters::prelude::*;
use std::path::Path;

use crate::plot::{register_fonts, FONT};

/// Which part of the box to draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Lower-left corner and side, in fractions of the box side.
    pub x0: f64,
    pub y0: f64,
    pub side: f64,
}

impl View {
    pub const WHOLE: View = View { x0: 0.0, y0: 0.0, side: 1.0 };
}

/// The slab of a 3D snapshot that is drawn: centres with
/// `|z − z0| ≤ half` (periodic in z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slab {
    pub z0: f64,
    pub half: f64,
}

impl Slab {
    /// A slab `thickness` thick about the mid-plane `z = L/2`.
    pub fn mid_plane(snap: &Snapshot, thickness: f64) -> Self {
        Self { z0: 0.5 * snap.lattice[8], half: 0.5 * thickness }
    }

    /// The offset of `z` from the mid-plane, the nearest periodic image.
    fn offset(&self, z: f64, l: f64) -> f64 {
        let d = (z - self.z0).rem_euclid(l);
        if d > 0.5 * l {
            d - l
        } else {
            d
        }
    }
}

/// The particles drawn, in drawing order: in 2D by increasing rate, so
/// fast (cluster-core) particles stay visible; in a 3D slab back to front.
fn drawing_order(snap: &Snapshot, slab: Option<Slab>) -> Vec<usize> {
    match slab {
        None => {
            let mut order: Vec<usize> = (0..snap.len()).collect();
            order.sort_by(|&a, &b| snap.collision_rate[a].total_cmp(&snap.collision_rate[b]));
            order
        }
        Some(s) => {
            let l = snap.lattice[8];
            let mut inside: Vec<(f64, usize)> = (0..snap.len())
                .map(|i| (s.offset(snap.positions[i][2], l), i))
                .filter(|(dz, _)| dz.abs() <= s.half)
                .collect();
            inside.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            inside.into_iter().map(|(_, i)| i).collect()
        }
    }
}

/// The colour scale: logarithmic between two positive rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateScale {
    pub lo: f64,
    pub hi: f64,
}

impl RateScale {
    /// From the 1st to the 99.5th percentile of the positive rates (a few
    /// extreme particles in a cluster core would otherwise squeeze the rest
    /// into one colour); a decade around the value when all are equal.
    pub fn from_rates(rates: &[f64]) -> Self {
        let mut pos: Vec<f64> = rates.iter().copied().filter(|r| *r > 0.0 && r.is_finite()).collect();
        if pos.is_empty() {
            return Self { lo: 0.1, hi: 1.0 };
        }
        pos.sort_by(f64::total_cmp);
        let q = |p: f64| pos[((p * (pos.len() - 1) as f64).round() as usize).min(pos.len() - 1)];
        let (lo, hi) = (q(0.01), q(0.995));
        if hi > lo * 1.0001 {
            Self { lo, hi }
        } else {
            Self { lo: lo / 3.0, hi: lo * 3.0 }
        }
    }

    /// Position on the scale in [0, 1] (rate 0 and below `lo` give 0).
    pub fn fraction(&self, rate: f64) -> f64 {
        if rate <= 0.0 {
            return 0.0;
        }
        ((rate.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())).clamp(0.0, 1.0)
    }
}

/// The "turbo" colour map (Mikhailov 2019, polynomial fit): blue for slow,
/// green in the middle, red for fast, as in the paper's pictures.
pub fn turbo(x: f64) -> RGBColor {
    let x = x.clamp(0.0, 1.0);
    let poly = |c: [f64; 6]| c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * c[5]))));
    let r = poly([0.135_721_38, 4.615_392_6, -42.660_322_6, 132.131_082_9, -152.942_393_9, 59.286_379_5]);
    let g = poly([0.091_402_61, 2.194_188_39, 4.842_966_58, -14.185_033_3, 4.277_298_55, 2.829_566_04]);
    let b = poly([0.106_673_3, 12.641_946_08, -60.582_048_36, 110.362_767_71, -89.903_109_13, 27.348_249_81]);
    let to8 = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    RGBColor(to8(r), to8(g), to8(b))
}

/// Colour of a position on the scale: turbo's range from 0.1 up (its
/// lowest tenth is nearly black).
pub fn colour(f: f64) -> RGBColor {
    turbo(0.1 + 0.9 * f)
}

/// Particles without a collision in the window (below any log scale).
pub const IDLE: RGBColor = RGBColor(190, 190, 190);

/// Side of the square picture area in pixels, and the whole image size.
const AREA: u32 = 900;
const MARGIN: u32 = 40;
const BAR_W: u32 = 28;
const WIDTH: u32 = MARGIN + AREA + 40 + BAR_W + 120;
const HEIGHT: u32 = MARGIN + AREA + 50;

/// Draws `snap` into a PNG at `path`: a 2D snapshot whole (`slab` is
/// `None`), a 3D one as the spheres of `slab` seen along z. The colour
/// scale is that of the particles drawn.
pub fn render_png(path: &Path, snap: &Snapshot, title: &str, view: View, slab: Option<Slab>) -> anyhow::Result<()> {
    register_fonts()?;
    let l = snap.lattice[0];
    let order = drawing_order(snap, slab);
    let drawn: Vec<f64> = order.iter().map(|&i| snap.collision_rate[i]).collect();
    let scale = RateScale::from_rates(&drawn);
    let (vx0, vy0, vside) = (view.x0 * l, view.y0 * l, view.side * l);
    let px_per_unit = AREA as f64 / vside;
    let radius = (0.5 * snap.diameter * px_per_unit).max(0.6);
    // Overlapping spheres of a slab need their outlines to be told apart.
    let outline = radius >= if slab.is_some() { 2.5 } else { 4.0 };
    // Pixels of the picture area, drawn first into a buffer.
    let mut pixels = vec![[255u8; 3]; (AREA * AREA) as usize];
    let reach = 0.5 * snap.diameter;
    for &i in &order {
        let rate = snap.collision_rate[i];
        let c = if rate > 0.0 { colour(scale.fraction(rate)) } else { IDLE };
        let edge = RGBColor((c.0 as f64 * 0.55) as u8, (c.1 as f64 * 0.55) as u8, (c.2 as f64 * 0.55) as u8);
        // Periodic: the offset from the view's corner in [−reach, L − reach).
        let off = |x: f64, x0: f64| {
            let d = (x - x0).rem_euclid(l);
            if d >= l - reach {
                d - l
            } else {
                d
            }
        };
        let (dx, dy) = (off(snap.positions[i][0], vx0), off(snap.positions[i][1], vy0));
        if dx > vside + reach || dy > vside + reach {
            continue;
        }
        let (cx, cy) = (dx * px_per_unit, (vside - dy) * px_per_unit);
        let (x_lo, x_hi) = ((cx - radius).floor().max(0.0) as i64, (cx + radius).ceil().min(AREA as f64 - 1.0) as i64);
        let (y_lo, y_hi) = ((cy - radius).floor().max(0.0) as i64, (cy + radius).ceil().min(AREA as f64 - 1.0) as i64);
        for py in y_lo..=y_hi {
            for px in x_lo..=x_hi {
                let (fx, fy) = (px as f64 + 0.5 - cx, py as f64 + 0.5 - cy);
                let r2 = fx * fx + fy * fy;
                if r2 <= radius * radius {
                    let col = if outline && r2 > (radius - 1.2).powi(2) { edge } else { c };
                    pixels[(py as u32 * AREA + px as u32) as usize] = [col.0, col.1, col.2];
                }
            }
        }
    }
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    for py in 0..AREA {
        for px in 0..AREA {
            let p = pixels[(py * AREA + px) as usize];
            if p != [255, 255, 255] {
                root.draw_pixel(((MARGIN + px) as i32, (MARGIN + py) as i32), &RGBColor(p[0], p[1], p[2]))
                    .map_err(|e| err(&e))?;
            }
        }
    }
    let (m, a) = (MARGIN as i32, AREA as i32);
    root.draw(&Rectangle::new([(m - 1, m - 1), (m + a, m + a)], BLACK.stroke_width(1))).map_err(|e| err(&e))?;
    let font = (FONT, 20).into_font();
    let small = (FONT, 16).into_font();
    root.draw(&Text::new(title.to_string(), (m, 10), font.clone())).map_err(|e| err(&e))?;
    let mut extent = format!("x {:.1}–{:.1}, y {:.1}–{:.1}", vx0, vx0 + vside, vy0, vy0 + vside);
    if let Some(s) = slab {
        extent += &format!(", z {:.1}–{:.1} ({} spheres, seen along z)", s.z0 - s.half, s.z0 + s.half, order.len());
    }
    extent += &format!(" (σ = {})", snap.diameter);
    root.draw(&Text::new(extent, (m, m + a + 12), small.clone())).map_err(|e| err(&e))?;
    // Colour bar: bottom = lo, top = hi, log ticks at 1, 2, 5 × 10^k.
    let bx = m + a + 40;
    for py in 0..AREA {
        let f = 1.0 - (py as f64 + 0.5) / AREA as f64;
        let c = colour(f);
        root.draw(&Rectangle::new([(bx, m + py as i32), (bx + BAR_W as i32, m + py as i32 + 1)], c.filled()))
            .map_err(|e| err(&e))?;
    }
    root.draw(&Rectangle::new([(bx, m), (bx + BAR_W as i32, m + a)], BLACK.stroke_width(1))).map_err(|e| err(&e))?;
    for tick in log_ticks(scale.lo, scale.hi) {
        let y = m + ((1.0 - scale.fraction(tick)) * AREA as f64).round() as i32;
        root.draw(&PathElement::new(vec![(bx + BAR_W as i32, y), (bx + BAR_W as i32 + 6, y)], BLACK))
            .map_err(|e| err(&e))?;
        root.draw(&Text::new(format_tick(tick), (bx + BAR_W as i32 + 9, y - 8), small.clone())).map_err(|e| err(&e))?;
    }
    root.draw(&Text::new("collision rate", (bx - 10, m + a + 12), small.clone())).map_err(|e| err(&e))?;
    root.draw(&Text::new("per unit time", (bx - 10, m + a + 30), small.clone())).map_err(|e| err(&e))?;
    // Below the extent, or on a line of its own under a slab's longer one.
    let (idle_x, idle_y) = if slab.is_some() { (m, m + a + 32) } else { (m + 430, m + a + 14) };
    root.draw(&Rectangle::new([(idle_x, idle_y), (idle_x + 14, idle_y + 14)], IDLE.filled())).map_err(|e| err(&e))?;
    root.draw(&Text::new("no collision in the window", (idle_x + 20, idle_y - 1), small)).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e)).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// 1, 2, 5 × 10^k inside `[lo, hi]` (the ends themselves when fewer than two fall inside).
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut ticks = Vec::new();
    let mut k = lo.log10().floor() as i32 - 1;
    while 10f64.powi(k) <= hi * 10.0 && ticks.len() < 64 {
        for m in [1.0, 2.0, 5.0] {
            let t = m * 10f64.powi(k);
            if t >= lo * (1.0 - 1e-9) && t <= hi * (1.0 + 1e-9) {
                ticks.push(t);
            }
        }
        k += 1;
    }
    if ticks.len() < 2 {
        ticks = vec![lo, hi];
    }
    ticks
}

fn format_tick(x: f64) -> String {
    if (1e-3..1e4).contains(&x.abs()) {
        let s = format!("{x:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{x:.0e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_and_ticks() {
        let s = RateScale::from_rates(&[0.0, 1.0, 10.0, 100.0]);
        assert_eq!((s.lo, s.hi), (1.0, 100.0));
        assert_eq!(s.fraction(10.0), 0.5);
        assert_eq!(s.fraction(0.0), 0.0);
        assert_eq!(log_ticks(1.0, 100.0), vec![1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]);
        assert_eq!(RateScale::from_rates(&[0.0; 3]), RateScale { lo: 0.1, hi: 1.0 });
        assert_eq!(format_tick(0.25), "0.25");
        assert_eq!(format_tick(20.0), "20");
        assert_eq!(turbo(0.0), RGBColor(35, 23, 27));
    }

    /// A slab keeps the centres within half its thickness of the
    /// mid-plane, periodic images included, and orders them back to front.
    #[test]
    fn a_slab_holds_the_spheres_about_the_mid_plane() {
        let l = 10.0;
        let zs = [5.0, 0.2, 6.4, 3.6, 9.9, 6.6, 5.5];
        let snap = Snapshot {
            lattice: [l, 0.0, 0.0, 0.0, l, 0.0, 0.0, 0.0, l],
            pbc: [true; 3],
            time: 1.0,
            tau: 1.0,
            diameter: 1.0,
            species: vec!["A".into(); zs.len()],
            positions: zs.iter().map(|&z| [1.0, 1.0, z]).collect(),
            velocities: vec![[0.0; 3]; zs.len()],
            collision_rate: vec![1.0; zs.len()],
            radius: vec![0.5; zs.len()],
            info: Vec::new(),
        };
        let slab = Slab::mid_plane(&snap, 3.0);
        assert_eq!(slab, Slab { z0: 5.0, half: 1.5 });
        // 3.6 (−1.4), 5.0, 5.5, 6.4 (+1.4); 6.6 is 1.6 away, 0.2 and 9.9 far.
        assert_eq!(drawing_order(&snap, Some(slab)), vec![3, 0, 6, 2]);
        let edge = Slab { z0: 0.5, half: 0.7 };
        assert_eq!(drawing_order(&snap, Some(edge)), vec![4, 1]);
        assert_eq!(drawing_order(&snap, None).len(), zs.len());
    }
}
