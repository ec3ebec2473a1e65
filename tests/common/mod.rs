//! What the integration tests of the program share: running it in a
//! folder, and the 2D gas that forms clusters. Each test file uses a part.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// `hardsoft args…` run in `dir`.
pub fn hardsoft(dir: &Path, args: &[&str]) -> Output {
    hardsoft_with(dir, args, &[])
}

/// [`hardsoft`] with the environment variables `env` set.
pub fn hardsoft_with(dir: &Path, args: &[&str], env: &[(&str, String)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hardsoft"));
    c.current_dir(dir).args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("program starts")
}

/// What the program wrote to stdout and stderr.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A scene file: its gas (`dim`, `particles`, `volume_fraction`,
/// `restitution`, `seed`), then `rest`, the other keys and sections.
pub fn scene(dim: usize, particles: usize, nu: f64, r: f64, seed: u64, rest: &str) -> String {
    format!("dim = {dim}\nparticles = {particles}\nvolume_fraction = {nu}\nrestitution = {r}\nseed = {seed}\n{rest}")
}

/// 2D and strongly dissipative (ν = 0.25, r = 0.8): `particles` leave the
/// HCS early and form clusters. ED with τ_c(0) = 0.01 to `tau`, clusters on
/// 60 samples, snapshots at `snapshots` (a TOML list of τ) with the middle
/// half zoomed.
pub fn clusters_2d(particles: usize, seed: u64, tau: f64, snapshots: &str) -> String {
    let rest = format!(
        r#"engines = ["ed"]
[init]
thermalize_collisions = 20
[stop]
tau = {tau:?}
[ed]
tau_c0 = 0.01
[observe]
clusters = true
[output]
samples = 60
snapshots = {snapshots}
snapshot_zoom = [0.5, 0.0, 0.5]
"#
    );
    scene(2, particles, 0.25, 0.8, seed, &rest)
}
