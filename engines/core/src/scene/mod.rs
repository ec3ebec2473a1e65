//! The scene: what to simulate, described in TOML. Unknown keys are refused;
//! every value is checked with a message that names the field, the value and
//! the allowed range.

mod model;
mod sections;
mod sweep;
mod validate;

pub use model::Scene;
pub use sections::{
    Calibrate, EdSection, EngineKind, Init, LammpsSection, LiggghtsSection, Limits, MdSection, Observe, Output, Param,
    Spacing, Stop, StopAt, Trajectory, TrajectoryFormat, DEFAULT_CLUSTER_GAP,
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

    /// The resolved scene, defaults filled in, as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
