//! The scene: what to simulate, described in TOML. Unknown keys are refused;
//! every value is checked with a message that names the field, the value and
//! the allowed range.

mod model;
mod sections;
mod sweep;
mod validate;

pub use model::Scene;
pub use sections::{
    Calibrate, CalibrateEnergy, EdSection, EngineKind, Init, LammpsSection, LiggghtsSection, Limits, MdSection,
    MdStart, Observe, OneOrList, Output, Param, SnapshotXyz, Spacing, StartLattice, Stop, StopAt, Trajectory,
    TrajectoryFormat, COMPRESSED_FROM, DEFAULT_CLUSTER_GAP, DEFAULT_SNAPSHOT_SLAB,
};
pub use sweep::Case;
pub use validate::{
    SceneError, COMPRESSION_CAP_2D, COMPRESSION_CAP_3D, MAX_PARTICLES, MAX_REPLICAS, MAX_SNAPSHOTS,
    MAX_TRAJECTORY_FRAMES,
};

impl Scene {
    /// Parses and checks a scene.
    pub fn from_toml(text: &str) -> Result<Self, SceneError> {
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse(e.to_string().trim_end().to_string()))?;
        scene.validate()?;
        Ok(scene)
    }

    /// Parses a scene with `sets` applied (`key=value`, dotted keys into
    /// sections: `md.steps_per_contact=100`; the value is TOML, or a string
    /// where it does not parse as one), then checks it as
    /// [`Scene::from_toml`] does, with the same messages.
    pub fn from_toml_with(text: &str, sets: &[String]) -> Result<Self, SceneError> {
        if sets.is_empty() {
            return Self::from_toml(text);
        }
        let parse = |e: toml::de::Error| SceneError::Parse(e.to_string().trim_end().to_string());
        let mut table: toml::Table = toml::from_str(text).map_err(parse)?;
        for set in sets {
            apply_set(&mut table, set)?;
        }
        Self::from_toml(&toml::to_string(&table).expect("a TOML table serialises"))
    }

    /// The resolved scene, defaults filled in, as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }
}

/// One `--set key=value` into the scene's table.
fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), SceneError> {
    let bad = |why: String| SceneError::Parse(format!("--set {set}: {why}"));
    let (key, raw) =
        set.split_once('=').ok_or_else(|| bad("expected KEY=VALUE, e.g. md.steps_per_contact=100".into()))?;
    let path: Vec<&str> = key.trim().split('.').map(str::trim).collect();
    if path.iter().any(|k| k.is_empty()) {
        return Err(bad(format!("`{key}` is not a key (dotted names such as md.steps_per_contact)")));
    }
    let raw = raw.trim();
    // TOML where it parses (numbers, booleans, lists, quoted strings), else
    // the text itself as a string.
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let (last, sections) = path.split_last().expect("at least one key");
    let mut at = table;
    for (i, k) in sections.iter().enumerate() {
        let entry = at.entry(k.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = entry.as_table_mut().ok_or_else(|| bad(format!("`{}` is not a section", path[..=i].join("."))))?;
    }
    at.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_is_checked_as_the_same_key_in_the_file() {
        let base = "dim = 3\nparticles = 300\nvolume_fraction = 0.25\nrestitution = 0.9\n[stop]\ntau = 2.0\n[md]\ntau_c0 = 0.1\n";
        let set = |s: &[&str]| Scene::from_toml_with(base, &s.iter().map(|x| x.to_string()).collect::<Vec<_>>());
        let s = set(&["md.steps_per_contact=100", "restitution=0.8", "engines=[\"ed\", \"md\"]"]).unwrap();
        assert_eq!(s.md.steps_per_contact, Some(Param::One(100.0)));
        assert_eq!(s.restitution, 0.8);
        assert_eq!(s.engines, vec![EngineKind::Ed, EngineKind::Md]);
        // The same message as the key written in the file.
        let in_file = Scene::from_toml(&base.replace("0.9", "1.5")).unwrap_err();
        assert_eq!(set(&["restitution=1.5"]).unwrap_err(), in_file);
        assert!(matches!(set(&["md.no_such_key=1"]), Err(SceneError::Parse(m)) if m.contains("no_such_key")));
        assert!(matches!(set(&["restitution"]), Err(SceneError::Parse(m)) if m.contains("KEY=VALUE")));
        assert!(matches!(set(&["restitution.x=1"]), Err(SceneError::Parse(m)) if m.contains("`restitution` is not")));
    }

    #[test]
    fn sweeps_expand_into_labelled_cases() {
        let s = Scene::from_toml(&format!(
            "{GOOD}engines = [\"ed\", \"md\"]\n[ed]\ntau_c0 = [0.1, 0.3, 1.0]\n[md]\ntau_c0 = [0.1, 0.3, 1.0]\n"
        ));
        // engines after a table belongs to the table: expect the error, then fix the order.
        assert!(s.is_err());
        let text = format!("engines = [\"ed\", \"md\"]\nreplicas = 4\n{GOOD}[ed]\ntau_c0 = [0.1, 0.3, 1]\n[md]\ntau_c0 = [0.1, 0.3, 1]\n");
        let s = Scene::from_toml(&text).unwrap();
        let cases = s.cases();
        let labels: Vec<&str> = cases.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(labels, ["tau_c0=0.1", "tau_c0=0.3", "tau_c0=1"]);
        assert_eq!(cases[1].scene.md_contact_time(), Some(0.3 * s.enskog_time0()));
        assert!(!cases[2].scene.is_sweep());
        let mixed =
            text.replace("[md]\ntau_c0 = [0.1, 0.3, 1]", "[md]\ntau_c0 = 0.01\nsteps_per_contact = [20, 50, 100]");
        let labels: Vec<String> = Scene::from_toml(&mixed).unwrap().cases().into_iter().map(|c| c.label).collect();
        assert_eq!(labels[0], "ed.tau_c0=0.1,md.steps_per_contact=20");
        let uneven = text.replace("[md]\ntau_c0 = [0.1, 0.3, 1]", "[md]\ntau_c0 = [0.1, 0.3]");
        let e = Scene::from_toml(&uneven).unwrap_err().to_string();
        assert!(e.contains("must have as many values"), "{e}");
        // Replica seeds: reproducible, distinct, replica 0 keeps the scene's `seed`.
        assert_eq!(s.replica_seed(0), s.seed);
        let seeds: std::collections::HashSet<u64> = (0..4).map(|k| s.replica_seed(k)).collect();
        assert_eq!(seeds.len(), 4);
        assert_eq!(Scene::from_toml(&s.to_toml()).unwrap(), s);
    }

    const GOOD: &str = r#"
dim = 3
particles = 1000
volume_fraction = 0.25
restitution = 0.99
[stop]
tau = 10.0
"#;

    #[test]
    fn minimal_scene_gets_defaults() {
        let s = Scene::from_toml(GOOD).unwrap();
        assert_eq!(s.seed, 1);
        assert_eq!(s.temperature, 1.0);
        assert_eq!(s.engines, vec![EngineKind::Ed]);
        assert_eq!(s.init.thermalize_collisions, 100.0);
        assert_eq!(s.output.samples, 200);
        assert_eq!(s.ed_contact_time(), 0.0);
        // the resolved form parses back to the same scene
        assert_eq!(Scene::from_toml(&s.to_toml()).unwrap(), s);
    }
}
