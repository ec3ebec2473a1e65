//! Regular starting lattices (Sec. 2.1) and the velocity draw of the shared
//! initial-state generator. The elastic thermalization run that follows is
//! the ED engine's job.
//!
//! Choice of lattice: the simple square/cubic lattice `n^D` with the smallest
//! `n` that holds N sites, as in the paper, when its spacing exceeds σ;
//! otherwise the smallest dense lattice that holds N with every site pair
//! farther apart than σ: hexagonal (`nx × ny` rows, 2D) or face-centred cubic
//! (`nx × ny × nz` cells of 4 sites, 3D), with one spacing per axis so that
//! any count finds a close fit. The first N sites (x fastest) are filled.

use crate::{PeriodicBox, Vector};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Gap kept between the closest lattice sites, relative to σ, so that the
/// start has no touching pair.
const SITE_GAP: f64 = 1e-9;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LatticeKind {
    Square,
    Cubic,
    Hexagonal,
    FaceCentredCubic,
}

/// A lattice in the box: `counts` cells per axis, `basis` sites per cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Lattice {
    pub kind: LatticeKind,
    pub counts: Vec<usize>,
    pub sites: usize,
    /// Closest distance between two sites (periodic images included).
    pub nearest: f64,
}

impl Lattice {
    pub fn describe(&self, particles: usize) -> String {
        let kind = match self.kind {
            LatticeKind::Square => "square",
            LatticeKind::Cubic => "simple cubic",
            LatticeKind::Hexagonal => "hexagonal",
            LatticeKind::FaceCentredCubic => "fcc",
        };
        let dims: Vec<String> = self.counts.iter().map(|c| c.to_string()).collect();
        let cells = if self.kind == LatticeKind::FaceCentredCubic { " cells" } else { "" };
        if particles == self.sites {
            format!("{kind} {}{cells}, {} sites, all filled", dims.join("x"), self.sites)
        } else {
            format!("{kind} {}{cells}, first {particles} of {} sites", dims.join("x"), self.sites)
        }
    }

    /// Site positions, x fastest; only the first `n` are returned.
    pub fn positions<const D: usize>(&self, pbox: &PeriodicBox, n: usize) -> Vec<Vector<D>> {
        let l = pbox.length;
        let mut out = Vec::with_capacity(n);
        match self.kind {
            LatticeKind::Square | LatticeKind::Cubic => {
                let m = self.counts[0];
                let a = l / m as f64;
                for idx in 0..n {
                    let mut rest = idx;
                    out.push(Vector::<D>::from_fn(|_, _| {
                        let i = rest % m;
                        rest /= m;
                        (i as f64 + 0.5) * a
                    }));
                }
            }
            LatticeKind::Hexagonal => {
                let (nx, ny) = (self.counts[0], self.counts[1]);
                let (dx, dy) = (l / nx as f64, l / ny as f64);
                for idx in 0..n {
                    let (i, j) = (idx % nx, idx / nx);
                    let shift = if j % 2 == 1 { 0.5 } else { 0.0 };
                    out.push(Vector::<D>::from_fn(|k, _| match k {
                        0 => (i as f64 + 0.25 + shift) * dx,
                        _ => (j as f64 + 0.5) * dy,
                    }));
                }
            }
            LatticeKind::FaceCentredCubic => {
                const BASIS: [[f64; 3]; 4] = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
                let c = &self.counts;
                let a = [l / c[0] as f64, l / c[1] as f64, l / c[2] as f64];
                for idx in 0..n {
                    let b = idx % 4;
                    let cell = idx / 4;
                    let ijk = [cell % c[0], (cell / c[0]) % c[1], cell / (c[0] * c[1])];
                    out.push(Vector::<D>::from_fn(|k, _| (ijk[k] as f64 + BASIS[b][k] + 0.25) * a[k]));
                }
            }
        }
        out
    }
}

/// Why no lattice fits: the densest start this generator can make for this count.
#[derive(Clone, Debug, PartialEq)]
pub struct NoLattice {
    pub densest_volume_fraction: f64,
    pub best: Lattice,
}

/// Picks the lattice for `n` particles of diameter `sigma` in `pbox` (see the
/// module notes).
pub fn choose(dim: usize, n: usize, sigma: f64, pbox: &PeriodicBox) -> Result<Lattice, NoLattice> {
    choose_kind(dim, n, sigma, pbox, false)
}

/// [`choose`], or with `crystal` the close-packed lattice (hexagonal, fcc)
/// even where the square or simple cubic one fits.
pub fn choose_kind(dim: usize, n: usize, sigma: f64, pbox: &PeriodicBox, crystal: bool) -> Result<Lattice, NoLattice> {
    assert!(n >= 1);
    let l = pbox.length;
    let need = sigma * (1.0 + SITE_GAP);
    let m = (n as f64).powf(1.0 / dim as f64).ceil() as usize;
    let m = if m.pow(dim as u32) < n { m + 1 } else { m };
    let simple = Lattice {
        kind: if dim == 2 { LatticeKind::Square } else { LatticeKind::Cubic },
        counts: vec![m; dim],
        sites: m.pow(dim as u32),
        nearest: l / m as f64,
    };
    if simple.nearest >= need && !crystal {
        return Ok(simple);
    }
    let candidates = if dim == 2 { hexagonal_candidates(n, l) } else { fcc_candidates(n, l) };
    let fitting = candidates
        .iter()
        .filter(|c| c.nearest >= need)
        .min_by(|a, b| a.sites.cmp(&b.sites).then(b.nearest.total_cmp(&a.nearest)));
    if let Some(c) = fitting {
        return Ok(c.clone());
    }
    let best = candidates
        .into_iter()
        .chain((!crystal).then_some(simple))
        .max_by(|a, b| a.nearest.total_cmp(&b.nearest))
        .expect("at least one candidate");
    let nu = n as f64 * crate::geometry::particle_volume(dim, sigma) / pbox.volume(dim);
    let densest = nu * (best.nearest / need).powi(dim as i32);
    Err(NoLattice { densest_volume_fraction: densest, best })
}

fn hexagonal_candidates(n: usize, l: f64) -> Vec<Lattice> {
    let limit = 2 * ((n as f64).sqrt().ceil() as usize) + 2;
    (2..=limit)
        .step_by(2)
        .map(|ny| {
            let nx = n.div_ceil(ny);
            let (dx, dy) = (l / nx as f64, l / ny as f64);
            let nearest = dx.min((0.25 * dx * dx + dy * dy).sqrt()).min(2.0 * dy);
            Lattice { kind: LatticeKind::Hexagonal, counts: vec![nx, ny], sites: nx * ny, nearest }
        })
        .collect()
}

fn fcc_candidates(n: usize, l: f64) -> Vec<Lattice> {
    let limit = ((n as f64 / 4.0).cbrt().ceil() as usize) + 2;
    let mut out = Vec::new();
    for ny in 1..=limit {
        for nz in 1..=limit {
            let nx = n.div_ceil(4 * ny * nz);
            let a = [l / nx as f64, l / ny as f64, l / nz as f64];
            let face = |p: usize, q: usize| 0.5 * (a[p] * a[p] + a[q] * a[q]).sqrt();
            let nearest = face(0, 1).min(face(0, 2)).min(face(1, 2)).min(a[0]).min(a[1]).min(a[2]);
            out.push(Lattice {
                kind: LatticeKind::FaceCentredCubic,
                counts: vec![nx, ny, nz],
                sites: 4 * nx * ny * nz,
                nearest,
            });
        }
    }
    out
}

/// `n` particles (σ = m = T0 = 1) on the lattice that [`choose`] picks at
/// volume fraction `nu`, with Maxwellian velocities and no thermalization:
/// the start of engine tests and benchmarks that need no ED run. Panics
/// when no lattice fits (use the ED initial-state generator there).
pub fn lattice_start<const D: usize>(n: usize, nu: f64, seed: u64) -> crate::State<D> {
    let pbox = PeriodicBox::for_volume_fraction(D, n, 1.0, nu);
    let lat = choose(D, n, 1.0, &pbox).unwrap_or_else(|e| {
        panic!("no lattice holds {n} particles at volume fraction {nu} (densest {})", e.densest_volume_fraction)
    });
    crate::State {
        pbox,
        diameter: 1.0,
        mass: 1.0,
        time: 0.0,
        positions: lat.positions(&pbox, n),
        velocities: maxwellian_velocities(n, 1.0, 1.0, seed),
        meta: vec![],
    }
}

/// Gaussian velocities with zero total momentum, scaled so that
/// `T = m Σ v² / (D N)` equals `temperature` (to round-off).
pub fn maxwellian_velocities<const D: usize>(n: usize, temperature: f64, mass: f64, seed: u64) -> Vec<Vector<D>> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut v: Vec<Vector<D>> = (0..n).map(|_| Vector::<D>::from_fn(|_, _| StandardNormal.sample(&mut rng))).collect();
    let mean = v.iter().fold(Vector::<D>::zeros(), |s, x| s + x) / n as f64;
    for x in &mut v {
        *x -= mean;
    }
    let t_now = mass * v.iter().map(|x| x.norm_squared()).sum::<f64>() / (D * n) as f64;
    let scale = (temperature / t_now).sqrt();
    for x in &mut v {
        *x *= scale;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn min_pair_distance<const D: usize>(p: &[Vector<D>], pbox: &PeriodicBox) -> f64 {
        let mut best = f64::INFINITY;
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                best = best.min(pbox.minimum_image(p[j] - p[i]).norm());
            }
        }
        best
    }

    #[test]
    fn chosen_lattices_keep_every_pair_apart() {
        // Whether or not a lattice fits, the one returned (or the best one on
        // failure) has the nearest distance it claims.
        for &(dim, nu) in &[(2usize, 0.80), (2, 0.3), (3, 0.60), (3, 0.25)] {
            for n in [2usize, 7, 100, 500, 1001] {
                let pbox = PeriodicBox::for_volume_fraction(dim, n, 1.0, nu);
                let (lat, fits) = match choose(dim, n, 1.0, &pbox) {
                    Ok(l) => (l, true),
                    Err(e) => {
                        assert!(e.densest_volume_fraction < nu);
                        (e.best, false)
                    }
                };
                let d = if dim == 2 {
                    min_pair_distance(&lat.positions::<2>(&pbox, lat.sites), &pbox)
                } else {
                    min_pair_distance(&lat.positions::<3>(&pbox, lat.sites), &pbox)
                };
                assert!(
                    (d - lat.nearest).abs() < 1e-9,
                    "{dim}D n={n}: {} claims {} has {d}",
                    lat.describe(n),
                    lat.nearest
                );
                assert_eq!(fits, d >= 1.0, "{dim}D n={n} nu={nu}");
                assert!(lat.sites >= n);
            }
        }
        // a large regular fcc start at ν = 0.6 fits without compression
        let pbox = PeriodicBox::for_volume_fraction(3, 4000, 1.0, 0.6);
        assert_eq!(choose(3, 4000, 1.0, &pbox).unwrap().kind, LatticeKind::FaceCentredCubic);
    }

    #[test]
    fn the_crystal_start_is_close_packed_where_the_square_lattice_fits() {
        // 2D, ν = 0.72: the square 105 × 105 lattice fits, the crystal start
        // takes the 97 × 112 rows that match the box (ny/nx ≈ 2/√3).
        let pbox = PeriodicBox::for_volume_fraction(2, 10864, 1.0, 0.72);
        assert_eq!(choose(2, 10864, 1.0, &pbox).unwrap().kind, LatticeKind::Square);
        let c = choose_kind(2, 10864, 1.0, &pbox, true).unwrap();
        assert_eq!((c.kind, c.counts.clone(), c.sites), (LatticeKind::Hexagonal, vec![97, 112], 10864));
        // 3D, ν = 0.45: simple cubic fits, the crystal is fcc 10³ cells.
        let pbox = PeriodicBox::for_volume_fraction(3, 4000, 1.0, 0.45);
        let c = choose_kind(3, 4000, 1.0, &pbox, true).unwrap();
        assert_eq!((c.kind, c.counts.clone()), (LatticeKind::FaceCentredCubic, vec![10, 10, 10]));
    }

    #[test]
    fn too_dense_reports_the_limit() {
        let pbox = PeriodicBox::for_volume_fraction(3, 4000, 1.0, 0.9);
        let e = choose(3, 4000, 1.0, &pbox).unwrap_err();
        assert!((e.densest_volume_fraction - 0.7405).abs() < 1e-3, "{}", e.densest_volume_fraction);
    }

    #[test]
    fn velocities_have_exact_temperature_and_no_momentum() {
        let v = maxwellian_velocities::<3>(1000, 2.0, 1.5, 7);
        let p = v.iter().fold(Vector::<3>::zeros(), |s, x| s + x);
        assert!(p.norm() < 1e-12);
        let t = 1.5 * v.iter().map(|x| x.norm_squared()).sum::<f64>() / 3000.0;
        assert!((t - 2.0).abs() < 1e-14);
    }
}
