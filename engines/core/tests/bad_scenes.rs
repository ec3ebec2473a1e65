//! Bad scenes: each gives its own clear message naming the field, the value
//! and the allowed range.
use hardsoft_core::Scene;

const BASE: &str = "dim = 3\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = 0.99\n";

/// (what is wrong, scene text, fragments the message must contain)
fn table() -> Vec<(&'static str, String, Vec<&'static str>)> {
    let stop = "[stop]\ntau = 10.0\n";
    vec![
        ("unknown key", format!("{BASE}colour = 3\n{stop}"), vec!["unknown field `colour`"]),
        ("unknown key in a section", format!("{BASE}{stop}[ed]\ncontacttime = 0.1\n"), vec!["unknown field `contacttime`"]),
        ("r > 1", format!("dim = 3\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = 1.2\n{stop}"), vec!["`restitution = 1.2`", "[0, 1]"]),
        ("r < 0", format!("dim = 3\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = -0.1\n{stop}"), vec!["`restitution = -0.1`", "[0, 1]"]),
        ("N < 2", format!("dim = 3\nparticles = 1\nvolume_fraction = 0.25\nrestitution = 0.9\n{stop}"), vec!["`particles = 1`", "at least 2"]),
        ("nu too high for 3D", format!("dim = 3\nparticles = 1000\nvolume_fraction = 0.9\nrestitution = 0.9\n{stop}"), vec!["`volume_fraction = 0.9`", "densest start", "3D", "0.74"]),
        ("nu too high for 2D", format!("dim = 2\nparticles = 1000\nvolume_fraction = 0.95\nrestitution = 0.9\n{stop}"), vec!["`volume_fraction = 0.95`", "densest start", "2D", "0.91"]),
        ("nu too high for a small count", format!("dim = 3\nparticles = 33\nvolume_fraction = 0.7\nrestitution = 0.9\n{stop}"), vec!["`volume_fraction = 0.7`", "for 33 particles"]),
        ("nu zero", format!("dim = 3\nparticles = 1000\nvolume_fraction = 0.0\nrestitution = 0.9\n{stop}"), vec!["`volume_fraction = 0`", "positive"]),
        ("two stop conditions", format!("{BASE}[stop]\ntau = 10.0\ntime = 5.0\n"), vec!["`stop = {tau, time}`", "exactly one"]),
        ("no stop condition", format!("{BASE}[stop]\n"), vec!["`stop = {}`", "exactly one"]),
        ("missing stop section", BASE.to_string(), vec!["missing field `stop`"]),
        ("tau with r = 1", "dim = 3\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = 1.0\n[stop]\ntau = 1.0\n".to_string(), vec!["`stop.tau = 1`", "restitution = 1", "`time` or `collisions`"]),
        ("wrong type", format!("dim = 3\nparticles = \"many\"\nvolume_fraction = 0.25\nrestitution = 0.9\n{stop}"), vec!["particles", "invalid type: string \"many\""]),
        ("dimension 4", format!("dim = 4\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = 0.9\n{stop}"), vec!["`dim = 4`", "2 or 3"]),
        ("unknown engine", format!("{BASE}engines = [\"ed\", \"gromacs\"]\n{stop}"), vec!["unknown variant `gromacs`", "ed"]),
        ("engine twice", format!("{BASE}engines = [\"ed\", \"ed\"]\n{stop}"), vec!["\"ed\" twice"]),
        ("both t_c forms", format!("{BASE}{stop}[ed]\ncontact_time = 0.1\ntau_c0 = 0.3\n"), vec!["`ed = {contact_time, tau_c0}`", "not both"]),
        ("negative t_c", format!("{BASE}{stop}[ed]\ncontact_time = -0.1\n"), vec!["`ed.contact_time = -0.1`"]),
        ("NaN", format!("dim = 3\nparticles = 1000\nvolume_fraction = nan\nrestitution = 0.9\n{stop}"), vec!["`volume_fraction = NaN`", "finite"]),
        ("negative thermalization", format!("{BASE}[init]\nthermalize_collisions = -5\n{stop}"), vec!["`init.thermalize_collisions = -5`"]),
        ("one sample", format!("{BASE}{stop}[output]\nsamples = 1\n"), vec!["`output.samples = 1`", "[2, 1000000]"]),
        ("unknown spacing", format!("{BASE}{stop}[output]\nspacing = \"cubic\"\n"), vec!["unknown variant `cubic`", "log", "linear"]),
        ("md without contact time", format!("{BASE}engines = [\"ed\", \"md\"]\n{stop}"), vec!["`md = {}`", "contact_time", "tau_c0"]),
        ("md with r = 0", format!("dim = 3\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = 0.0\nengines = [\"md\"]\n{stop}[md]\ntau_c0 = 0.01\n"), vec!["`restitution = 0`", "overdamped"]),
        ("md box too small", format!("dim = 3\nparticles = 3\nvolume_fraction = 0.25\nrestitution = 0.9\nengines = [\"md\"]\n{stop}[md]\ntau_c0 = 0.01\n"), vec!["`particles = 3`", "wider than two diameters"]),
        ("unknown lammps pair style", format!("{BASE}{stop}[lammps]\npair_style = \"lj/cut\"\n"), vec!["`lammps.pair_style = \"lj/cut\"`", "gran/hooke"]),
        ("zero mpi ranks", format!("{BASE}{stop}[liggghts]\nmpi_ranks = 0\n"), vec!["`liggghts.mpi_ranks = 0`", "[1, 4096]"]),
        ("references with a collision stop", format!("{BASE}engines = [\"lammps\"]\n[stop]\ncollisions = 10\n[md]\ntau_c0 = 0.01\n"), vec!["`stop.collisions = 10`", "do not count collisions"]),
        ("calibrate alpha not increasing", format!("{BASE}replicas = 4\nengines = [\"ed\", \"md\"]\n{stop}[md]\ntau_c0 = 0.1\n[calibrate]\nalpha = [0.5, 0.3, 0.7, 1.0]\n"), vec!["`calibrate.alpha = [0.5, 0.3, 0.7, 1.0]`", "increasing"]),
        ("calibrate with few replicas", format!("{BASE}replicas = 2\nengines = [\"ed\", \"md\"]\n{stop}[md]\ntau_c0 = 0.1\n[calibrate]\n"), vec!["`replicas = 2`", "at least 4 for calibrate"]),
        ("calibrate without md", format!("{BASE}replicas = 4\n{stop}[calibrate]\n"), vec!["`engines = [\"ed\"]`", "must include \"md\""]),
        ("soft start without an engine that uses it", format!("{BASE}{stop}[md]\ntau_c0 = 0.1\nstart = \"soft-thermalized\"\n"), vec!["`md.start = \"soft-thermalized\"`", "ED always starts"]),
        ("compressed start too dense", format!("dim = 2\nparticles = 400\nvolume_fraction = 0.85\nrestitution = 0.9\n{stop}[init]\nlattice = \"compressed\"\n"), vec!["`volume_fraction = 0.85`", "compressed start reaches in 2D (0.82"]),
        ("unknown start lattice", format!("{BASE}{stop}[init]\nlattice = \"bcc\"\n"), vec!["unknown variant `bcc`", "auto", "crystal"]),
        ("unknown md start", format!("{BASE}engines = [\"md\"]\n{stop}[md]\ntau_c0 = 0.1\nstart = \"relaxed\"\n"), vec!["unknown variant `relaxed`", "shared", "soft-thermalized"]),
        ("calibrate energy twice", format!("{BASE}replicas = 4\nengines = [\"ed\", \"md\"]\n{stop}[md]\ntau_c0 = 0.1\n[calibrate]\nenergy = [\"total\", \"total\"]\n"), vec!["calibrate.energy", "each energy once"]),
        ("calibrate unknown energy in a list", format!("{BASE}replicas = 4\nengines = [\"ed\", \"md\"]\n{stop}[md]\ntau_c0 = 0.1\n[calibrate]\nenergy = [\"kinetic\", \"free\"]\n"), vec!["unknown variant `free`", "kinetic", "total"]),
        ("calibrate no start", format!("{BASE}replicas = 4\nengines = [\"ed\", \"md\"]\n{stop}[md]\ntau_c0 = 0.1\n[calibrate]\nstart = []\n"), vec!["`calibrate.start = []`", "at least one"]),
        ("calibrate at a bad restitution", format!("{BASE}replicas = 4\nengines = [\"ed\", \"md\"]\n{stop}[md]\ntau_c0 = 0.1\n[calibrate]\nrestitution = [1.5]\n"), vec!["`calibrate.restitution = 1.5`", "invalid scene"]),
        ("zero wall budget", format!("{BASE}{stop}[limits]\nwall_minutes = 0\n"), vec!["`limits.wall_minutes = 0`", "positive number of minutes"]),
        ("cluster gap above 1", format!("{BASE}{stop}[observe]\nclusters = true\ncluster_gap = 1.5\n"), vec!["`observe.cluster_gap = 1.5`", "(0, 1]", "units of σ"]),
        ("cluster gap zero", format!("{BASE}{stop}[observe]\nclusters = true\ncluster_gap = 0\n"), vec!["`observe.cluster_gap = 0`", "(0, 1]"]),
        ("cluster gap without clusters", format!("{BASE}{stop}[observe]\ncluster_gap = 0.2\n"), vec!["`observe.cluster_gap = 0.2`", "no effect without `observe.clusters = true`"]),
        ("contacts with a reference engine only", format!("{BASE}engines = [\"lammps\"]\n{stop}[md]\ntau_c0 = 0.01\n[observe]\ncontacts = true\n"), vec!["`observe.contacts = true`", "\"ed\" or \"md\""]),
        ("contacts not a flag", format!("{BASE}{stop}[observe]\ncontacts = 1\n"), vec!["contacts", "invalid type: integer `1`, expected a boolean"]),
        ("clusters with a reference engine only", format!("{BASE}engines = [\"lammps\"]\n{stop}[md]\ntau_c0 = 0.01\n[observe]\nclusters = true\n"), vec!["`observe.clusters = true`", "\"ed\" or \"md\""]),
        ("snapshot after the stop", format!("{BASE}{stop}[output]\nsnapshots = [5.0, 20.0]\n"), vec!["`output.snapshots = [5.0, 20.0]`", "[0, 10]", "not 20"]),
        ("negative snapshot", format!("{BASE}{stop}[output]\nsnapshots = [-1.0]\n"), vec!["`output.snapshots = [-1.0]`", "not -1"]),
        ("snapshots out of order", format!("{BASE}{stop}[output]\nsnapshots = [5.0, 2.0]\n"), vec!["`output.snapshots = [5.0, 2.0]`", "increasing"]),
        ("snapshots with a collision stop", format!("{BASE}[stop]\ncollisions = 10\n[output]\nsnapshots = [1.0]\n"), vec!["`output.snapshots = [1.0]`", "not `collisions`"]),
        ("snapshots with r = 1", "dim = 3\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = 1.0\n[stop]\ntime = 5.0\n[output]\nsnapshots = [1.0]\n".to_string(), vec!["`output.snapshots = [1.0]`", "restitution = 1"]),
        ("zoom of two numbers", format!("{BASE}{stop}[output]\nsnapshots = [1.0]\nsnapshot_zoom = [0.5, 0.5]\n"), vec!["`output.snapshot_zoom = [0.5, 0.5]`", "[x0, y0, side]"]),
        ("zoom without snapshots", format!("{BASE}{stop}[output]\nsnapshot_zoom = [0.5, 0.0, 0.5]\n"), vec!["`output.snapshot_zoom = [0.5, 0.0, 0.5]`", "no effect without `output.snapshots`"]),
        // BASE's box: 1000 spheres at ν = 0.25 give L = 12.79 σ.
        ("slab thicker than the box", format!("{BASE}{stop}[output]\nsnapshots = [1.0]\nsnapshot_slab = 20.0\n"), vec!["`output.snapshot_slab = 20`", "(0, 12.7", "diameters"]),
        ("slab of zero thickness", format!("{BASE}{stop}[output]\nsnapshots = [1.0]\nsnapshot_slab = 0.0\n"), vec!["`output.snapshot_slab = 0`", "must lie in (0,"]),
        ("slab in 2D", format!("dim = 2\nparticles = 1000\nvolume_fraction = 0.25\nrestitution = 0.9\n{stop}[output]\nsnapshots = [1.0]\nsnapshot_slab = 3.0\n"), vec!["`output.snapshot_slab = 3`", "dim is 2"]),
        ("slab without snapshots", format!("{BASE}{stop}[output]\nsnapshot_slab = 3.0\n"), vec!["output.snapshot_slab", "no effect without `output.snapshots`"]),
        ("xyz choice without snapshots", format!("{BASE}{stop}[output]\nsnapshot_xyz = \"last\"\n"), vec!["output.snapshot_xyz", "no effect without `output.snapshots`"]),
        ("unknown xyz choice", format!("{BASE}{stop}[output]\nsnapshots = [1.0]\nsnapshot_xyz = \"first\"\n"), vec!["unknown variant `first`", "all", "last"]),
        ("negative temperature", format!("{BASE}temperature = -1.0\n{stop}"), vec!["`temperature = -1`", "positive"]),
    ]
}

#[test]
fn every_bad_scene_has_its_own_clear_message() {
    let mut seen = std::collections::HashSet::new();
    for (what, text, fragments) in table() {
        let err = Scene::from_toml(&text).expect_err(what).to_string();
        for f in &fragments {
            assert!(err.contains(f), "{what}: message lacks `{f}`:\n{err}");
        }
        assert!(seen.insert(err.clone()), "{what}: message not distinct:\n{err}");
    }
    assert!(seen.len() >= 10);
}

#[test]
fn the_contacts_key_is_written_only_when_on() {
    // Off (the default), a scene writes the bytes it wrote before the key
    // existed; on, it reads back as written and reaches the MD config.
    let base = format!("{BASE}engines = [\"ed\", \"md\"]\n[stop]\ntau = 1.0\n[md]\ntau_c0 = 0.01\n");
    let off = Scene::from_toml(&base).unwrap();
    assert!(!off.to_toml().contains("contacts"));
    assert!(!off.md_config().unwrap().contact_stats);
    let on = Scene::from_toml(&format!("{base}[observe]\ncontacts = true\n")).unwrap();
    assert!(on.to_toml().contains("contacts = true"));
    assert_eq!(Scene::from_toml(&on.to_toml()).unwrap(), on);
    assert!(on.md_config().unwrap().contact_stats);
}

#[test]
fn the_new_md_and_calibrate_keys_keep_older_scenes_byte_identical() {
    let base =
        format!("{BASE}replicas = 4\nengines = [\"ed\", \"md\"]\n[stop]\ntau = 1.0\n[md]\ntau_c0 = 0.1\n[calibrate]\n");
    let old = Scene::from_toml(&base).unwrap().to_toml();
    assert!(!old.contains("start") && !old.contains("energy") && !old.contains("contacts"), "{old}");
    let one = Scene::from_toml(&format!("{base}energy = \"total\"\n")).unwrap();
    assert!(one.to_toml().contains("energy = \"total\""), "one value is written as a value");
    let two = Scene::from_toml(&format!(
        "{base}energy = [\"kinetic\", \"total\"]\nstart = [\"shared\", \"soft-thermalized\"]\n"
    ))
    .unwrap();
    let again = Scene::from_toml(&two.to_toml()).unwrap();
    assert_eq!(two, again, "lists round-trip");
    assert_eq!(two.calibrate.as_ref().unwrap().energy.0.len(), 2);
    let soft =
        Scene::from_toml(&base.replace("tau_c0 = 0.1\n", "tau_c0 = 0.1\nstart = \"soft-thermalized\"\n")).unwrap();
    assert!(soft.to_toml().contains("start = \"soft-thermalized\""));
}
