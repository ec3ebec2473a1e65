//! Starting configurations from other programs and trajectories other
//! programs read: a state exported for LAMMPS/LIGGGHTS and written back by
//! them (`write_data`, and a dump at 17 digits) imports to the same
//! positions and velocities bit for bit; a trajectory frame read back as
//! extended XYZ too; ASE reads hardsoft's trajectory and snapshot; LAMMPS
//! reads a `lammps-dump` frame; a bad file is refused with its own message
//! and nothing written. The codes and ASE are skipped when missing, unless
//! `HARDSOFT_REQUIRE_REFERENCES=1` / `HARDSOFT_REQUIRE_ASE=1` (set by
//! `.ci/test`).

mod common;

use common::{hardsoft, scene, text};
use hardsoft_core::xyz::Snapshot;
use std::path::Path;
use std::process::Command;

/// 3D, N = 125, ν = 0.25, r = 0.9: ED (TC) and MD to τ = 1, a few seconds.
fn gas(rest: &str) -> String {
    scene(
        3,
        125,
        0.25,
        0.9,
        3,
        &format!(
            "engines = [\"ed\", \"md\"]\n[stop]\ntau = 1.0\n[ed]\ntau_c0 = 0.003\n[md]\ntau_c0 = 0.003\n\
             steps_per_contact = 20\n[output]\nsamples = 11\n{rest}"
        ),
    )
}

fn available(cmd: &str, require: &str) -> bool {
    let ok = Command::new("sh").args(["-c", &format!("command -v {cmd}")]).output().is_ok_and(|o| o.status.success());
    if !ok {
        assert_ne!(std::env::var(require).as_deref(), Ok("1"), "{cmd} is not installed");
        eprintln!("SKIPPED: {cmd} is not installed");
    }
    ok
}

/// A Python that imports ASE: the one on PATH, or the system's (Debian's
/// `python3-ase` installs for `/usr/bin/python3`, which a pyenv or venv on
/// PATH hides).
fn ase_python() -> Option<&'static str> {
    let found = ["python3", "/usr/bin/python3"]
        .into_iter()
        .find(|p| Command::new(p).args(["-c", "import ase"]).output().is_ok_and(|o| o.status.success()));
    if found.is_none() {
        assert_ne!(std::env::var("HARDSOFT_REQUIRE_ASE").as_deref(), Ok("1"), "ASE is not installed");
        eprintln!("SKIPPED: neither python3 nor /usr/bin/python3 can import ase");
    }
    found
}

/// The particle lines of a state file (positions and velocities, 17 digits).
fn particle_lines(path: &Path) -> Vec<String> {
    let t = std::fs::read_to_string(path).unwrap();
    let body: Vec<&str> = t.lines().collect();
    let start = body.iter().position(|l| *l == "data").unwrap() + 1;
    body[start..body.len() - 1].iter().map(|l| l.to_string()).collect()
}

fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "{}", text(o));
}

fn run_code(dir: &Path, binary: &str, deck: &str) {
    std::fs::write(dir.join("in.rt"), deck).unwrap();
    let o = Command::new(binary).current_dir(dir).args(["-in", "in.rt", "-log", "none", "-nocite"]).output().unwrap();
    ok(&o);
}

#[test]
fn lammps_and_liggghts_write_back_the_exported_state_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("gas.toml"), gas("")).unwrap();
    ok(&hardsoft(d, &["init", "gas.toml", "--out", "state.txt", "--quiet"]));
    let original = particle_lines(&d.join("state.txt"));
    // Export and import back: the same state file, byte for byte (meta
    // lines and time travel as comments of the data file).
    ok(&hardsoft(d, &["export", "lammps", "gas.toml", "--out", "lmp", "--state", "state.txt", "--quiet"]));
    ok(&hardsoft(d, &["init", "gas.toml", "--from", "lmp/data.hardsoft", "--out", "back.txt", "--quiet"]));
    assert_eq!(std::fs::read(d.join("back.txt")).unwrap(), std::fs::read(d.join("state.txt")).unwrap());
    let mut imported = vec![];
    if available("lmp", "HARDSOFT_REQUIRE_REFERENCES") {
        run_code(
            &d.join("lmp"),
            "lmp",
            "units lj\natom_style sphere\nboundary p p p\nread_data data.hardsoft\nwrite_data out.data nocoeff\n\
             write_dump all custom out.dump id x y z vx vy vz radius modify format float %.17g\n",
        );
        imported.extend(["lmp/out.data", "lmp/out.dump"]);
    }
    if available("liggghts", "HARDSOFT_REQUIRE_REFERENCES") {
        ok(&hardsoft(d, &["export", "liggghts", "gas.toml", "--out", "lig", "--state", "state.txt", "--quiet"]));
        // LIGGGHTS has no `format float`: a whole-line format; `run 0`
        // (which needs the granular pair style) writes the dump.
        let mut deck = String::from(
            "units lj\natom_style granular\nboundary p p p\nnewton off\ncommunicate single vel yes\n\
             read_data data.hardsoft\npair_style gran model hooke/stiffness tangential no_history limitForce off\n\
             pair_coeff * *\n",
        );
        for name in ["kn", "kt", "gamman", "gammat", "coefficientFriction"] {
            deck.push_str(&format!("fix {name} all property/global {name} peratomtypepair 1 0.0\n"));
        }
        deck.push_str(
            "write_data out.data\ndump d all custom 1 out.dump id x y z vx vy vz radius\n\
             dump_modify d format \"%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g\"\nrun 0\n",
        );
        run_code(&d.join("lig"), "liggghts", &deck);
        imported.extend(["lig/out.data", "lig/out.dump"]);
    }
    for (k, file) in imported.iter().enumerate() {
        let out = format!("imported-{k}.txt");
        ok(&hardsoft(d, &["init", "gas.toml", "--from", file, "--out", &out, "--quiet"]));
        assert_eq!(particle_lines(&d.join(&out)), original, "{file}");
    }
}

/// Frames of an extended-XYZ file, each parsed by hardsoft's reader.
fn frames(path: &Path) -> Vec<Snapshot> {
    let t = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = t.lines().collect();
    let mut out = vec![];
    let mut i = 0;
    while i < lines.len() {
        let n: usize = lines[i].parse().unwrap();
        out.push(Snapshot::from_text(&(lines[i..i + n + 2].join("\n") + "\n")).unwrap());
        i += n + 2;
    }
    out
}

const ASE_SCRIPT: &str = r#"
import json, sys, ase.io
out = []
for a in ase.io.read(sys.argv[1], index=":"):
    out.append({"positions": a.get_positions().tolist(), "cell": a.get_cell().tolist(),
                "pbc": [bool(p) for p in a.get_pbc()], "radius": a.arrays["radius"].tolist(),
                "velo": a.arrays["velo"].tolist(),
                "time": a.info.get("Time", a.info.get("time")), "tau": a.info["tau"]})
print(json.dumps(out))
"#;

#[test]
fn trajectories_are_read_by_ase_and_back_as_starting_configurations() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = gas("snapshots = [0.5]\ntrajectory = { every_tau = 0.25, format = \"extxyz\" }\n");
    std::fs::write(d.join("gas.toml"), &s).unwrap();
    ok(&hardsoft(d, &["run", "gas.toml", "--out", "run", "--quiet"]));
    let scene = hardsoft_core::Scene::from_toml(&s).unwrap();
    let traj = frames(&d.join("run/trajectory-ed.xyz"));
    assert_eq!(traj.len(), 5, "τ = 0, 0.25, …, 1");
    for (k, f) in traj.iter().enumerate() {
        let t = hardsoft_core::theory::time_from_scaled(3, 0.9, scene.enskog_time0(), 0.25 * k as f64);
        // ED stops exactly at a time target; τ of the frame is that time's.
        assert_eq!(f.time, t, "frame {k}");
        assert!((f.tau - 0.25 * k as f64).abs() <= 1e-12, "frame {k}: tau {}", f.tau);
        assert!(f.radius.iter().all(|&r| r == 0.5));
    }
    let md = frames(&d.join("run/trajectory-md.xyz"));
    assert_eq!(md.len(), 5);
    if let Some(python) = ase_python() {
        for (file, ours) in [
            ("run/trajectory-ed.xyz", traj.clone()),
            ("run/snapshots/tau_0.5.xyz", frames(&d.join("run/snapshots/tau_0.5.xyz"))),
        ] {
            let o = Command::new(python).args(["-c", ASE_SCRIPT, file]).current_dir(d).output().unwrap();
            ok(&o);
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            let got = v.as_array().unwrap();
            assert_eq!(got.len(), ours.len(), "{file}");
            for (g, f) in got.iter().zip(&ours) {
                // ASE parses the same decimal strings: the same doubles.
                let pos: Vec<[f64; 3]> = serde_json::from_value(g["positions"].clone()).unwrap();
                assert_eq!(pos, f.positions, "{file}");
                let velo: Vec<[f64; 3]> = serde_json::from_value(g["velo"].clone()).unwrap();
                assert_eq!(velo, f.velocities, "{file}");
                let cell: Vec<[f64; 3]> = serde_json::from_value(g["cell"].clone()).unwrap();
                assert_eq!(cell.concat(), f.lattice.to_vec(), "{file}");
                assert_eq!(g["pbc"], serde_json::json!(f.pbc), "{file}");
                let radius: Vec<f64> = serde_json::from_value(g["radius"].clone()).unwrap();
                assert_eq!(radius, f.radius, "{file}");
                assert_eq!(g["time"].as_f64(), Some(f.time), "{file}");
                assert_eq!(g["tau"].as_f64(), Some(f.tau), "{file}");
            }
        }
    }
    // Frame 2 as a starting configuration: its positions and velocities, bit for bit.
    ok(&hardsoft(
        d,
        &["init", "gas.toml", "--from", "run/trajectory-ed.xyz", "--frame", "2", "--out", "f2.txt", "--quiet"],
    ));
    let lines = particle_lines(&d.join("f2.txt"));
    for (line, (x, v)) in lines.iter().zip(traj[2].positions.iter().zip(&traj[2].velocities)) {
        let nums: Vec<f64> = line.split(' ').map(|w| w.parse().unwrap()).collect();
        assert_eq!(nums, [x[0], x[1], x[2], v[0], v[1], v[2]]);
    }
    let o = hardsoft(d, &["init", "gas.toml", "--from", "run/trajectory-ed.xyz", "--frame", "5", "--out", "f5.txt"]);
    assert!(
        !o.status.success() && text(&o).contains("frame 5 asked for, but the file holds 5 frame(s)"),
        "{}",
        text(&o)
    );
    assert!(!d.join("f5.txt").exists());
}

#[test]
fn lammps_reads_a_lammps_dump_trajectory_frame() {
    if !available("lmp", "HARDSOFT_REQUIRE_REFERENCES") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("gas.toml"), gas("trajectory = { every_tau = 0.5, format = \"lammps-dump\" }\n")).unwrap();
    ok(&hardsoft(d, &["run", "gas.toml", "--out", "run", "--quiet"]));
    let dump = std::fs::read_to_string(d.join("run/trajectory-ed.lammpstrj")).unwrap();
    assert_eq!(dump.matches("ITEM: TIMESTEP").count(), 3);
    let l: f64 = dump.lines().nth(7).unwrap().split(' ').nth(1).unwrap().parse().unwrap();
    run_code(
        &d.join("run"),
        "lmp",
        &format!(
            "units lj\natom_style sphere\nboundary p p p\nregion b block 0 {l:?} 0 {l:?} 0 {l:?}\ncreate_box 1 b\n\
             read_dump trajectory-ed.lammpstrj 1 x y z vx vy vz add keep box no\n\
             write_dump all custom back.dump id x y z vx vy vz modify format float %.17g sort id\n"
        ),
    );
    ok(&hardsoft(d, &["init", "gas.toml", "--from", "run/back.dump", "--out", "back.txt", "--quiet"]));
    ok(&hardsoft(
        d,
        &["init", "gas.toml", "--from", "run/trajectory-ed.lammpstrj", "--frame", "1", "--out", "f1.txt", "--quiet"],
    ));
    assert_eq!(particle_lines(&d.join("back.txt")), particle_lines(&d.join("f1.txt")));
}

#[test]
fn bad_starting_configurations_are_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("gas.toml"), gas("")).unwrap();
    ok(&hardsoft(d, &["init", "gas.toml", "--out", "state.txt", "--quiet"]));
    ok(&hardsoft(d, &["export", "lammps", "gas.toml", "--out", "exp", "--state", "state.txt", "--quiet"]));
    let data = std::fs::read_to_string(d.join("exp/data.hardsoft")).unwrap();
    let lines: Vec<&str> = data.lines().collect();
    let atom = |id: usize| lines.iter().position(|l| l.starts_with(&format!("{id} 1 "))).unwrap();
    let (i1, i2) = (atom(1), atom(2));
    // Particle 2 moved 0.9σ from particle 1 (an overlap of 0.1σ), along
    // the first axis direction where no third particle comes within σ.
    let l: f64 = hardsoft_core::Scene::from_toml(&gas("")).unwrap().pbox().length;
    let position = |i: usize| -> Vec<f64> { lines[i].split(' ').skip(4).map(|w| w.parse().unwrap()).collect() };
    let others: Vec<Vec<f64>> = (3..=125).map(|id| position(atom(id))).collect();
    let p1 = position(i1);
    let image = |a: f64| a - l * (a / l).round();
    let near = |q: &[f64], o: &[f64]| (0..3).map(|k| image(q[k] - o[k]).powi(2)).sum::<f64>().sqrt() < 1.0;
    let moved = (0..6)
        .map(|m| {
            let mut q = p1.clone();
            q[m / 2] = (q[m / 2] + if m % 2 == 0 { 0.9 } else { -0.9 }).rem_euclid(l);
            q
        })
        .find(|q| !others.iter().any(|o| near(q, o)))
        .expect("a free direction");
    let mut overlap: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    overlap[i2] = format!("2 1 1 1 {:?} {:?} {:?}", moved[0], moved[1], moved[2]);
    let box_wrong = data.replacen(&format!("{:.16e} xlo", l), &format!("{:.16e} xlo", l * 1.01), 1);
    let dump = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
                ITEM: ATOMS id x y vx vy vz\n1 0.5 0.5 0 0 0\n";
    // Atom 2 and its velocity left out, the count made to fit the rest.
    let fewer: Vec<&str> = lines.iter().copied().filter(|l| !l.starts_with("2 ")).collect();
    let fewer = fewer.join("\n").replacen("125 atoms", "124 atoms", 1) + "\n";
    let cases = [
        ("overlap.data", overlap.join("\n") + "\n", "particles 0 and 1 (from 0, in the order of the state) overlap by"),
        ("box.data", box_wrong, "does not match the scene's 3D box"),
        ("missing.dump", dump.to_string(), "the column `z` is missing"),
        ("count.data", fewer, "the file holds 124 particles but the scene says particles = 125"),
    ];
    for (file, content, message) in &cases {
        std::fs::write(d.join(file), content).unwrap();
        let out = format!("run-{file}");
        let o = hardsoft(d, &["run", "gas.toml", "--state", file, "--out", &out, "--quiet"]);
        assert!(!o.status.success(), "{file}: {}", text(&o));
        assert!(text(&o).contains(message), "{file}: expected `{message}` in {}", text(&o));
        assert!(!d.join(&out).exists(), "{file}: {out} was written");
        let o = hardsoft(d, &["init", "gas.toml", "--from", file, "--out", "x.txt"]);
        assert!(!o.status.success() && text(&o).contains(message), "{file}: {}", text(&o));
        assert!(!d.join("x.txt").exists());
    }
    // Soft spheres alone take the 0.1σ overlap (`[md] max_overlap` = 0.5);
    // ED takes it once relaxed by a growth run, and provenance says so.
    let md_only = gas("").replace("engines = [\"ed\", \"md\"]", "engines = [\"md\"]");
    std::fs::write(d.join("md.toml"), md_only).unwrap();
    ok(&hardsoft(d, &["init", "md.toml", "--from", "overlap.data", "--out", "md-state.txt", "--quiet"]));
    std::fs::write(d.join("relax.toml"), gas("[init]\nrelax_overlaps = true\n")).unwrap();
    ok(&hardsoft(d, &["run", "relax.toml", "--state", "overlap.data", "--out", "relaxed", "--quiet"]));
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("relaxed/provenance.json")).unwrap()).unwrap();
    let how = &prov["initial_state"]["how"];
    assert_eq!(how["format"], "lammps-data", "{prov}");
    let relaxed = how["relaxed_overlap"].as_f64().unwrap();
    assert!((relaxed - 0.1).abs() < 1e-9, "{how}");
    assert!(how["thermalized"].as_str().unwrap().starts_with("no"), "{how}");
}
