//! The periodic box (cubic in 3D, square in 2D) and minimum-image geometry.

use crate::Vector;

/// A periodic box of side `length`, origin at 0: coordinates live in `[0, L)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicBox {
    pub length: f64,
}

impl PeriodicBox {
    pub fn new(length: f64) -> Self {
        assert!(length.is_finite() && length > 0.0, "box length must be positive");
        Self { length }
    }

    /// Side length from particle count, diameter and volume fraction:
    /// `ν = N v_D / L^D` with `v_2 = π a²`, `v_3 = 4π a³/3`.
    pub fn for_volume_fraction(dim: usize, particles: usize, diameter: f64, nu: f64) -> Self {
        let v = particle_volume(dim, diameter);
        Self::new((particles as f64 * v / nu).powf(1.0 / dim as f64))
    }

    pub fn volume(&self, dim: usize) -> f64 {
        self.length.powi(dim as i32)
    }

    /// Minimum-image displacement of `d` (the closest periodic image in a
    /// cubic box).
    #[inline(always)]
    pub fn minimum_image<const D: usize>(&self, mut d: Vector<D>) -> Vector<D> {
        let l = self.length;
        for k in 0..D {
            d[k] -= l * (d[k] / l).round();
        }
        d
    }

    /// Maps a coordinate into `[0, L)`.
    #[inline(always)]
    pub fn wrap<const D: usize>(&self, mut x: Vector<D>) -> Vector<D> {
        let l = self.length;
        for k in 0..D {
            x[k] = wrap_coordinate(x[k], l);
        }
        x
    }
}

/// `x mod L` in `[0, L)`; guards the round-off case where `x - floor` gives `L`.
#[inline(always)]
pub fn wrap_coordinate(x: f64, l: f64) -> f64 {
    let mut y = x - l * (x / l).floor();
    if y >= l {
        y -= l;
    }
    if y < 0.0 {
        y = 0.0;
    }
    y
}

/// Volume (area in 2D) of one particle of diameter `σ`.
pub fn particle_volume(dim: usize, diameter: f64) -> f64 {
    let a = 0.5 * diameter;
    match dim {
        2 => std::f64::consts::PI * a * a,
        3 => 4.0 / 3.0 * std::f64::consts::PI * a * a * a,
        _ => panic!("dimension must be 2 or 3"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_picks_closest() {
        let b = PeriodicBox::new(10.0);
        let d = b.minimum_image(Vector::<3>::new(9.0, -6.0, 4.9));
        assert_eq!(d, Vector::<3>::new(-1.0, 4.0, 4.9));
    }

    #[test]
    fn wrap_stays_in_box() {
        for x in [-1e-17, -10.0, 10.0, 9.999_999_999_999_998, 25.5] {
            let y = wrap_coordinate(x, 10.0);
            assert!((0.0..10.0).contains(&y), "{x} -> {y}");
        }
    }

    #[test]
    fn box_from_volume_fraction() {
        let b = PeriodicBox::for_volume_fraction(2, 100, 1.0, std::f64::consts::PI / 4.0);
        approx::assert_relative_eq!(b.length, 10.0, max_relative = 1e-14);
    }
}
