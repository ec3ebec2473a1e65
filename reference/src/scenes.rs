//! Built-in scenes: the TOML files of `reference/scenes/`, embedded in the
//! binary so that `hardsoft run NAME` works from any folder.

use anyhow::Context;
use hardsoft_core::Scene;
use hardsoft_series::{bad_input, refuse};
use std::path::Path;

pub const BUILTIN: &[(&str, &str)] = &[
    ("hcs-3d", include_str!("../scenes/hcs-3d.toml")),
    ("hcs-2d", include_str!("../scenes/hcs-2d.toml")),
    ("elastic-3d", include_str!("../scenes/elastic-3d.toml")),
    ("tc-3d", include_str!("../scenes/tc-3d.toml")),
    ("ed-md-3d", include_str!("../scenes/ed-md-3d.toml")),
    ("calibrate-fig2", include_str!("../scenes/calibrate-fig2.toml")),
    ("calibrate-nu-r", include_str!("../scenes/calibrate-nu-r.toml")),
    // Figs. 1, 3, 4, 5: one scene per restitution (clusters and snapshots on).
    ("fig1-r0.99", include_str!("../scenes/fig1-r0.99.toml")),
    ("fig1-r0.95", include_str!("../scenes/fig1-r0.95.toml")),
    ("fig1-r0.9", include_str!("../scenes/fig1-r0.9.toml")),
    ("fig1-r0.8", include_str!("../scenes/fig1-r0.8.toml")),
    // The saturation regime over replicas, in a smaller box.
    ("fig1-saturation", include_str!("../scenes/fig1-saturation.toml")),
    // Cluster growth in 3D (report `fig1-3d`, beside the 2D runs).
    ("fig1-3d-r0.9", include_str!("../scenes/fig1-3d-r0.9.toml")),
    ("fig1-3d-r0.8", include_str!("../scenes/fig1-3d-r0.8.toml")),
    ("fig2-left", include_str!("../scenes/fig2-left.toml")),
    ("fig2-right", include_str!("../scenes/fig2-right.toml")),
    // The map of alpha (`hardsoft calibrate calibrate-map`): one calibration
    // per contact time of the main grid, side lines in N, a 2D block.
    ("calibrate-map-tc0.03", include_str!("../scenes/calibrate-map-tc0.03.toml")),
    ("calibrate-map-tc0.1", include_str!("../scenes/calibrate-map-tc0.1.toml")),
    ("calibrate-map-tc0.3", include_str!("../scenes/calibrate-map-tc0.3.toml")),
    ("calibrate-map-tc1", include_str!("../scenes/calibrate-map-tc1.toml")),
    ("calibrate-map-n1000", include_str!("../scenes/calibrate-map-n1000.toml")),
    ("calibrate-map-n8000", include_str!("../scenes/calibrate-map-n8000.toml")),
    ("calibrate-map-2d", include_str!("../scenes/calibrate-map-2d.toml")),
    // The measurement behind the ED-against-J checks (docs/physics.md).
    ("j-error", include_str!("../scenes/j-error.toml")),
    // The same measurement at nu = 0.1, 0.25, 0.4 (`--set volume_fraction`).
    ("j-dense", include_str!("../scenes/j-dense.toml")),
];

/// A built-in scene's file as it is, comments included (`hardsoft scenes
/// --print NAME`).
pub fn builtin_text(name: &str) -> anyhow::Result<&'static str> {
    match BUILTIN.iter().find(|(n, _)| *n == name) {
        Some((_, text)) => Ok(text),
        None => {
            let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
            Err(refuse(format_args!("no built-in scene named `{name}`; built-in scenes: {}", names.join(", "))))
        }
    }
}

/// [`load`] with `--set key=value` overrides applied before the scene's
/// checks ([`Scene::from_toml_with`]).
pub fn load_with(spec: &str, sets: &[String]) -> anyhow::Result<(String, Scene)> {
    let path = Path::new(spec);
    let (name, text, what) = if path.is_file() {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read scene file {spec}"))?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scene".into());
        (name, text, format!("scene file {spec}"))
    } else if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == spec) {
        (name.to_string(), text.to_string(), format!("built-in scene {name}"))
    } else {
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        return Err(refuse(format_args!(
            "no scene file and no built-in scene named `{spec}`; built-in scenes: {}",
            names.join(", ")
        )));
    };
    let scene = Scene::from_toml_with(&text, sets).map_err(|e| bad_input(anyhow::Error::new(e).context(what)))?;
    Ok((name, scene))
}

/// A scene from a file path or a built-in name, with the name to use for it.
pub fn load(spec: &str) -> anyhow::Result<(String, Scene)> {
    load_with(spec, &[])
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_builtin_scene_parses() {
        for (name, _) in super::BUILTIN {
            super::load(name).unwrap();
        }
    }
}
