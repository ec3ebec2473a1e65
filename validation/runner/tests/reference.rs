//! Tests of the LAMMPS/LIGGGHTS reference adapters
//! (`hardsoft_reference`): data file, deck parameters, log
//! parser, trajectory agreement with our MD, missing binaries. Each
//! tolerance carries its reason; run with `--nocapture` to see the measured
//! numbers.
//!
//! The trajectory tests need `lmp` and `liggghts` (`apt-get install lammps
//! liggghts`). Without a binary they print `SKIPPED …` and pass, unless
//! `HARDSOFT_REQUIRE_REFERENCES=1`, which turns the skip into a failure.

use hardsoft_core::{Engine, Scene, State, Target};
use hardsoft_md::{ContactLaw, MdEngine};
use hardsoft_reference::data::{read_data_file, DataFile};
use hardsoft_reference::log::{parse_log, LogError};
use hardsoft_reference::{
    export, lammps, liggghts, locate_binary, output_schedule, run, ExportedDeck, PairStyle, ReferenceCode,
    ReferenceError, ReferenceOptions, ReferenceRun, COLUMNS,
};
use hardsoft_runner::state::obtain_state;
use std::path::PathBuf;
use std::time::Instant;

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("reference-tests").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 3D, N = 343, ν = 0.25, r = 0.9, τ_c(0) = 0.05 (t_c = 7.1e-3 ≪ t_E(0) =
/// 0.142), 50 steps per contact, to t = 1 (about 6 collisions per particle).
fn scene_3d() -> Scene {
    scene_3d_with("time = 1.0", "")
}

fn scene_3d_with(stop: &str, md: &str) -> Scene {
    parity_scene(3, 343, stop, md)
}

/// 2D, N = 256, ν = 0.25, r = 0.9, τ_c(0) = 0.05, to t = 4 (about 6
/// collisions per particle; t_E(0) = 0.56).
fn scene_2d() -> Scene {
    parity_scene(2, 256, "time = 4.0", "")
}

/// The gas of the parity tests (ν = 0.25, r = 0.9, τ_c(0) = 0.05, 21
/// linear samples), run by our MD and both codes: `stop` is the `[stop]`
/// section, `md` more keys of `[md]`.
fn parity_scene(dim: usize, particles: usize, stop: &str, md: &str) -> Scene {
    Scene::from_toml(&format!(
        r#"
description = "reference parity {dim}D"
dim = {dim}
particles = {particles}
volume_fraction = 0.25
restitution = 0.9
seed = 7
engines = ["md", "lammps", "liggghts"]
[stop]
{stop}
[md]
tau_c0 = 0.05
{md}
[output]
samples = 21
spacing = "linear"
"#
    ))
    .unwrap()
}

fn state<const D: usize>(scene: &Scene) -> State<D> {
    obtain_state::<D>(scene, None, false).unwrap().0
}

fn options(style: PairStyle) -> ReferenceOptions {
    ReferenceOptions { pair_style: style, ..Default::default() }
}

// --- data file ----------------------------------------------------------------

fn check_round_trip<const D: usize>(code: ReferenceCode, scene: &Scene) {
    let s = state::<D>(scene);
    let dir = scratch(&format!("data-{}-{D}d", code.name()));
    let deck = export(code, scene, &s, &dir, &ReferenceOptions::default()).unwrap();
    let back: DataFile = read_data_file(&std::fs::read_to_string(&deck.data).unwrap()).unwrap();
    assert_eq!(back.atoms.len(), s.len());
    for (i, (a, (id, v))) in back.atoms.iter().zip(&back.velocities).enumerate() {
        assert_eq!((a.id, *id, a.atom_type), (i + 1, i + 1, 1));
        assert_eq!(a.diameter.to_bits(), s.diameter.to_bits());
        assert_eq!(a.density.to_bits(), deck.parameters.density.to_bits());
        for k in 0..3 {
            let (x, vx) = if k < D { (s.positions[i][k], s.velocities[i][k]) } else { (0.0, 0.0) };
            // Bitwise: 17 significant digits read back exactly.
            assert_eq!(a.position[k].to_bits(), x.to_bits(), "particle {i} x[{k}]");
            assert_eq!(v[k].to_bits(), vx.to_bits(), "particle {i} v[{k}]");
            assert_eq!(v[3 + k], 0.0);
        }
    }
    for k in 0..D {
        assert_eq!(back.bounds[k], (0.0, s.pbox.length));
    }
    // The code's own product gives the mass exactly (not to round-off).
    let m = match code {
        ReferenceCode::Lammps => lammps::mass_from_density(back.atoms[0].density, back.atoms[0].diameter),
        ReferenceCode::Liggghts => liggghts::mass_from_density(D, back.atoms[0].density, back.atoms[0].diameter),
    };
    assert_eq!(m, s.mass, "{} {D}D mass from density", code.name());
}

#[test]
fn data_file_round_trip_is_bitwise() {
    for code in [ReferenceCode::Lammps, ReferenceCode::Liggghts] {
        check_round_trip::<3>(code, &scene_3d());
        check_round_trip::<2>(code, &scene_2d());
    }
    // The two mass conventions differ in 2D only.
    let (lammps_code, liggghts_code) = (ReferenceCode::Lammps.code(), ReferenceCode::Liggghts.code());
    let lmp = lammps_code.density_for_mass(3, 1.0, 1.0).unwrap();
    assert_eq!(lammps_code.density_for_mass(2, 1.0, 1.0).unwrap(), lmp);
    assert_eq!(liggghts_code.density_for_mass(3, 1.0, 1.0).unwrap(), lmp);
    let lig2 = liggghts_code.density_for_mass(2, 1.0, 1.0).unwrap();
    assert!((lig2 / lmp - 2.0 / 3.0).abs() < 1e-15, "disc area / sphere volume = 3/2 at a = 1/2");
    // Masses other than 1 and other diameters are exact as well.
    for (m, d) in [(2.5, 1.0), (1.0, 0.7), (3.0, 2.0)] {
        assert_eq!(lammps::mass_from_density(lammps_code.density_for_mass(3, m, d).unwrap(), d), m);
        for dim in [2, 3] {
            let rho = liggghts_code.density_for_mass(dim, m, d).unwrap();
            assert_eq!(liggghts::mass_from_density(dim, rho, d), m);
        }
    }
}

// --- deck parameters ------------------------------------------------------------

/// The numbers after `prefix` on the deck's (only) line starting with it.
fn deck_numbers(deck: &str, prefix: &str) -> Vec<String> {
    let lines: Vec<&str> = deck.lines().filter(|l| l.starts_with(prefix)).collect();
    assert_eq!(lines.len(), 1, "one `{prefix}` line expected");
    lines[0][prefix.len()..].split_whitespace().map(str::to_string).collect()
}

fn f(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("`{s}` is not a number"))
}

fn check_deck<const D: usize>(code: ReferenceCode, style: PairStyle, scene: &Scene) {
    let s = state::<D>(scene);
    let dir = scratch(&format!("deck-{}-{}-{D}d", code.name(), style.name().replace('/', "-")));
    let deck = export(code, scene, &s, &dir, &options(style)).unwrap();
    let text = std::fs::read_to_string(&deck.input).unwrap();
    let cfg = scene.md_config().unwrap();
    let law = ContactLaw::new(cfg.contact_time, cfg.restitution, s.mass, cfg.clamp).unwrap();
    let (k, g) = match (code, style) {
        (ReferenceCode::Lammps, PairStyle::GranHooke) => {
            let a = deck_numbers(&text, "pair_style      gran/hooke");
            assert_eq!(a.len(), 6, "Kn Kt gamma_n gamma_t xmu dampflag");
            assert_eq!([&a[1], &a[3], &a[4], &a[5]], ["0.0", "0.0", "0.0", "0"], "Kt, gamma_t, xmu, dampflag");
            (f(&a[0]), f(&a[2]))
        }
        (ReferenceCode::Lammps, PairStyle::Granular) => {
            let a = deck_numbers(&text, "pair_coeff      * * hooke");
            assert_eq!(&a[2..], ["tangential", "linear_nohistory", "0.0", "0.0", "damping", "mass_velocity"]);
            (f(&a[0]), f(&a[1]))
        }
        (ReferenceCode::Liggghts, _) => {
            let prop = |name: &str| deck_numbers(&text, &format!("fix             hs{name} all property/global"));
            assert_eq!(prop("Kt")[1..], ["peratomtypepair", "1", "0.0"]);
            assert_eq!(prop("Gt")[1..], ["peratomtypepair", "1", "0.0"]);
            assert_eq!(prop("Mu")[0], "coefficientFriction");
            assert_eq!(prop("Mu")[3], "0.0");
            assert!(text.contains("pair_style      gran model hooke/stiffness tangential no_history limitForce off"));
            assert!(text.contains("communicate     single vel yes"));
            (f(&prop("Kn")[3]), f(&prop("Gn")[3]))
        }
    };
    // Equal to the printed digits: the shortest text that reads back to the
    // same f64, so the comparison is bitwise.
    assert_eq!(k.to_bits(), law.stiffness().to_bits(), "k");
    assert_eq!(g.to_bits(), law.damping_per_reduced_mass().to_bits(), "gamma/m_red");
    let dt = f(&deck_numbers(&text, "timestep")[0]);
    assert_eq!(dt.to_bits(), cfg.dt.to_bits(), "dt");
    assert_eq!(deck.parameters.stiffness, law.stiffness());
    assert_eq!(deck.parameters.damping, law.damping());
    // The rest of the setting.
    for line in ["units           lj", "newton          off", "fix             hsNVE all nve"] {
        assert!(text.contains(line), "{line}");
    }
    assert_eq!(deck_numbers(&text, "dimension")[0], D.to_string());
    assert_eq!(text.contains("enforce2d"), D == 2);
    assert!(text.contains("thermo_modify   norm no format float %.17g"));
    assert_eq!(text.lines().filter(|l| l.starts_with("run ")).count(), 1, "one single run");
    assert!(text.is_ascii(), "the codes read bytes: the deck is ASCII");
    assert!(text.contains("reference parity"), "the deck names the scene");
    let steps: u64 = deck_numbers(&text, "run")[0].parse().unwrap();
    assert_eq!(steps, *deck.schedule.last().unwrap());
}

#[test]
fn deck_parameters_are_the_contact_law() {
    for style in [PairStyle::GranHooke, PairStyle::Granular] {
        check_deck::<3>(ReferenceCode::Lammps, style, &scene_3d());
        check_deck::<2>(ReferenceCode::Lammps, style, &scene_2d());
    }
    check_deck::<3>(ReferenceCode::Liggghts, PairStyle::GranHooke, &scene_3d());
    check_deck::<2>(ReferenceCode::Liggghts, PairStyle::GranHooke, &scene_2d());
}

#[test]
fn clamp_and_step_options_reach_the_deck() {
    let scene = scene_3d_with("time = 1.0", "clamp = true\nsteps_per_contact = 20");
    let s = state::<3>(&scene);
    let d = scratch("deck-clamp");
    let deck = export(ReferenceCode::Lammps, &scene, &s, &d, &options(PairStyle::GranHooke)).unwrap();
    let text = std::fs::read_to_string(&deck.input).unwrap();
    assert!(deck_numbers(&text, "pair_style      gran/hooke").last().unwrap() == "limit_damping");
    assert_eq!(f(&deck_numbers(&text, "timestep")[0]), scene.md_contact_time().unwrap() / 20.0);
    let deck = export(ReferenceCode::Lammps, &scene, &s, &d, &options(PairStyle::Granular)).unwrap();
    let text = std::fs::read_to_string(&deck.input).unwrap();
    assert!(deck_numbers(&text, "pair_coeff      * * hooke").last().unwrap() == "limit_damping");
    let deck = export(ReferenceCode::Liggghts, &scene, &s, &d, &ReferenceOptions::default()).unwrap();
    assert!(std::fs::read_to_string(&deck.input).unwrap().contains("limitForce on"));
}

#[test]
fn schedule_is_the_md_engines_step_boundaries() {
    // The first step boundary at or after each time, with 1e-9·dt slack.
    let dt = 0.1;
    let grid = [0.0, 1e-12, 0.05, 0.1, 0.1 + 1e-12, 0.3 * (1.0 / 3.0) * 3.0, 0.31, 0.2];
    assert_eq!(output_schedule(&grid, 0.0, dt), vec![0, 0, 1, 1, 1, 3, 4, 4]);
    assert_eq!(output_schedule(&[1.0, 1.25], 1.0, 0.1), vec![0, 3]);
}

#[test]
fn collision_stops_are_refused() {
    // The scene refuses a collision stop with a reference engine up front...
    let text = |engines: &str| {
        format!(
            "dim = 3\nparticles = 343\nvolume_fraction = 0.25\nrestitution = 0.9\nengines = [{engines}]\n\
             [stop]\ncollisions = 2.0\n[md]\ntau_c0 = 0.05\n"
        )
    };
    let e = Scene::from_toml(&text("\"md\", \"lammps\"")).unwrap_err().to_string();
    assert!(e.contains("stop.collisions") && e.contains("do not count collisions"), "{e}");
    // ...and the adapter itself refuses one handed to it from an MD-only scene.
    let scene = Scene::from_toml(&text("\"md\"")).unwrap();
    let s = state::<3>(&scene);
    for code in [ReferenceCode::Lammps, ReferenceCode::Liggghts] {
        let e = export(code, &scene, &s, &scratch("deck-collisions"), &ReferenceOptions::default()).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("stop.collisions is not supported") && e.contains("does not count collisions"), "{e}");
    }
}

// --- log parser -------------------------------------------------------------------

/// A LAMMPS log (29 Sep 2021, echo on), cut down: a warning inside the
/// block, two `run` commands (the second repeats step 3).
const LAMMPS_LOG: &str = "\
LAMMPS (29 Sep 2021 - Update 2)
OMP_NUM_THREADS environment is not set. Defaulting to 1 thread. (src/comm.cpp:98)
  using 1 OpenMP thread(s) per MPI task
units lj
thermo_style    custom step c_hsKE c_hsCont c_hsMulti v_hsPx v_hsPy v_hsPz
run 3
Per MPI rank memory allocation (min/avg/max) = 4.329 | 4.329 | 4.329 Mbytes
Step c_hsKE c_hsCont c_hsMulti v_hsPx v_hsPy v_hsPz 
       0 310.84124014271077 0 0 -30.92980771370188 1e-15 0 
       1 306.83210802542982 6 0 -30.929807713701877 1e-15 0 
WARNING: Communication cutoff adjusted to 1.3 (src/comm.cpp:739)
       3 218.64804363549783 46 6 -30.929807713701862 1e-15 0 
Loop time of 0.0186311 on 1 procs for 3 steps with 216 atoms

Performance: 4637516.621 tau/day, 53675.424 timesteps/s
run 2
Step c_hsKE c_hsCont c_hsMulti v_hsPx v_hsPy v_hsPz 
       3 218.6480436354978 46 6 -30.929807713701862 1e-15 0 
       5 123.90831831933518 34 1 -30.929807713701837 1e-15 0 
Loop time of 0.0177702 on 1 procs for 2 steps with 216 atoms
Total wall time: 0:00:00
";

/// A LIGGGHTS 3.8.0 block: padded header, no `c_`/`v_` prefixes.
const LIGGGHTS_LOG: &str = "\
LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, git commit unknown)
units lj
Setting up run at Sun Dec 13 12:54:49 2026

Memory usage per processor = 2.45267 Mbytes
    Step           hsKE     hsCont        hsMulti           hsPx 
       0 310.84124014271077 0 0 -30.92980771370188 
     100 306.83210802542982 6 0 -30.929807713701877 
Loop time of 0.0512939 on 1 procs for 100 steps with 216 atoms, finish time Sun Dec 13 12:54:49 2026
";

#[test]
fn log_parser_reads_recorded_logs() {
    let log = parse_log(LAMMPS_LOG).unwrap();
    assert_eq!(log.version.as_deref(), Some("LAMMPS (29 Sep 2021 - Update 2)"));
    assert_eq!(log.blocks.len(), 2);
    assert_eq!(log.columns(), ["Step", "hsKE", "hsCont", "hsMulti", "hsPx", "hsPy", "hsPz"]);
    assert_eq!(log.warnings.len(), 1);
    assert_eq!(log.blocks[0].steps, [0, 1, 3]);
    let by_step = log.rows_by_step();
    assert_eq!(by_step.keys().copied().collect::<Vec<_>>(), [0, 1, 3, 5]);
    // A repeated step keeps the row of the first block; numbers read exactly.
    assert_eq!(by_step[&3][1], f("218.64804363549783"));
    assert_eq!(by_step[&5][1], f("123.90831831933518"));
    assert_eq!(log.column("hsKE").unwrap().len(), 5);

    let log = parse_log(LIGGGHTS_LOG).unwrap();
    assert!(log.version.as_deref().unwrap().starts_with("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0"));
    assert_eq!(log.columns(), ["Step", "hsKE", "hsCont", "hsMulti", "hsPx"]);
    assert_eq!(log.blocks[0].rows[1][1], f("306.83210802542982"));
}

#[test]
fn log_parser_refuses_truncated_and_failed_logs() {
    let cut = &LAMMPS_LOG[..LAMMPS_LOG.find("Loop time of 0.0177702").unwrap()];
    let e = parse_log(cut).unwrap_err();
    assert_eq!(e, LogError::Truncated { header_line: 17, rows: 2 });
    assert!(e.to_string().contains("truncated"), "{e}");
    // Cut in the middle of a row: the row is not a row.
    let cut = &LIGGGHTS_LOG[..LIGGGHTS_LOG.find("306.83").unwrap() + 3];
    assert!(matches!(parse_log(cut), Err(LogError::BadRow { .. })), "{:?}", parse_log(cut));
    let failed = LAMMPS_LOG.replace("WARNING: Communication", "ERROR: Lost atoms: original 216 current 215");
    let e = parse_log(&failed).unwrap_err().to_string();
    assert!(e.contains("ERROR: Lost atoms"), "{e}");
    assert_eq!(parse_log("LAMMPS (29 Sep 2021)\nunits lj\n"), Err(LogError::NoThermo));
}

// --- missing binaries -------------------------------------------------------------

#[test]
fn missing_binary_names_the_package() {
    let scene = scene_3d();
    let s = state::<3>(&scene);
    for (code, package) in
        [(ReferenceCode::Lammps, "apt-get install lammps"), (ReferenceCode::Liggghts, "apt-get install liggghts")]
    {
        let opts = ReferenceOptions { binary: Some("/nonexistent/bin/code".into()), ..Default::default() };
        let e = run(code, &scene, &s, &scratch("missing"), &opts).unwrap_err();
        assert!(matches!(e.downcast_ref::<ReferenceError>(), Some(ReferenceError::MissingBinary { .. })));
        let e = e.to_string();
        assert!(e.contains(package) && e.contains("/nonexistent/bin/code"), "{e}");
        let opts = ReferenceOptions { binary: Some("hardsoft-no-such-code".into()), ..Default::default() };
        let e = locate_binary(code, &opts).unwrap_err().to_string();
        assert!(e.contains(package) && e.contains("in PATH"), "{e}");
    }
}

// --- trajectories -----------------------------------------------------------------

/// Whether `code` can run here; prints the notice of a skip.
fn available(code: ReferenceCode) -> bool {
    match locate_binary(code, &ReferenceOptions::default()) {
        Ok(_) => true,
        Err(e) => {
            if std::env::var("HARDSOFT_REQUIRE_REFERENCES").as_deref() == Ok("1") {
                panic!("HARDSOFT_REQUIRE_REFERENCES=1 but {e}");
            }
            eprintln!("SKIPPED {} trajectory comparison: {e}", code.display_name());
            false
        }
    }
}

/// Our MD at one sample of the deck's grid.
struct MdSample {
    steps: u64,
    kinetic: f64,
    collisions_per_particle: f64,
    contacts_per_particle: f64,
    /// `(K + U)/K(0)`, as `md.csv`'s `E_total`.
    e_total: f64,
}

/// Our MD stepped to the deck's grid.
fn md_series<const D: usize>(scene: &Scene, s: &State<D>, deck: &ExportedDeck) -> Vec<MdSample> {
    let mut md = MdEngine::new(s, scene.md_config().unwrap()).unwrap();
    let n = s.len() as f64;
    let k0 = md.kinetic_energy();
    deck.grid
        .iter()
        .map(|&t| {
            md.advance(Target::Time(t)).unwrap();
            MdSample {
                steps: md.steps(),
                kinetic: md.kinetic_energy(),
                collisions_per_particle: 2.0 * md.collisions() as f64 / n,
                contacts_per_particle: md.contacts_per_particle(),
                e_total: md.total_energy() / k0,
            }
        })
        .collect()
}

fn column(run: &ReferenceRun, name: &str) -> Vec<f64> {
    let k = run.table.header.iter().position(|h| h == name).unwrap();
    run.table.rows.iter().map(|r| r[k].as_f64().unwrap()).collect()
}

struct Case {
    label: &'static str,
    code: ReferenceCode,
    options: ReferenceOptions,
}

fn cases() -> Vec<Case> {
    let mpi = ReferenceOptions { mpi_ranks: 2, ..Default::default() };
    vec![
        Case { label: "LAMMPS gran/hooke", code: ReferenceCode::Lammps, options: options(PairStyle::GranHooke) },
        Case { label: "LAMMPS granular", code: ReferenceCode::Lammps, options: options(PairStyle::Granular) },
        Case {
            label: "LIGGGHTS hooke/stiffness",
            code: ReferenceCode::Liggghts,
            options: options(PairStyle::GranHooke),
        },
        Case { label: "LAMMPS gran/hooke, 2 MPI ranks", code: ReferenceCode::Lammps, options: mpi },
    ]
}

/// Runs every case on the scene's state and compares the kinetic energy
/// with our MD at each sample; returns the largest relative difference
/// per case up to `upto` collisions per particle (ours).
fn compare<const D: usize>(scene: &Scene, tag: &str, upto: f64, tolerance: f64) {
    compare_from::<D>(scene, &state::<D>(scene), tag, upto, tolerance);
}

/// [`compare`] from the state `s`: the kinetic energy and `E_total` (whose
/// elastic part the codes' dumped overlaps give) against our MD's.
fn compare_from<const D: usize>(scene: &Scene, s: &State<D>, tag: &str, upto: f64, tolerance: f64) {
    let s = s.clone();
    let mut ours: Option<Vec<MdSample>> = None;
    let mut report = Vec::new();
    for case in cases() {
        if !available(case.code) {
            continue;
        }
        let dir = scratch(&format!("run-{tag}-{}", case.label.replace([' ', '/', ','], "_")));
        let t0 = Instant::now();
        let r = run(case.code, scene, &s, &dir, &case.options).unwrap_or_else(|e| panic!("{}: {e:#}", case.label));
        let wall = t0.elapsed().as_secs_f64();
        assert_eq!(r.table.header, COLUMNS);
        let md = ours.get_or_insert_with(|| md_series::<D>(scene, &s, &r.deck));
        // The deck samples at the steps our engine stops at.
        let md_steps: Vec<u64> = md.iter().map(|m| m.steps).collect();
        assert_eq!(r.deck.schedule, md_steps, "{}: schedule", case.label);
        assert_eq!(column(&r, "step").iter().map(|&x| x as u64).collect::<Vec<_>>(), md_steps);
        let ke = column(&r, "kinetic_energy");
        let contacts = column(&r, "contacts_per_particle");
        let e_total = column(&r, "E_total");
        let t = column(&r, "t");
        println!(
            "{tag} {}: {} ({} steps, {:.2} s wall, {:.2e} atom-steps/s incl. start-up)",
            case.label,
            r.version,
            r.deck.parameters.steps,
            wall,
            r.deck.parameters.steps as f64 * s.len() as f64 / r.wall_s
        );
        println!("      t   coll/particle   |K_code/K_md - 1|   |E_total code/md - 1|   contacts/particle code md");
        let (mut worst, mut worst_total): (f64, f64) = (0.0, 0.0);
        for (k, m) in md.iter().enumerate() {
            let rel = (ke[k] / m.kinetic - 1.0).abs();
            let rel_total = (e_total[k] / m.e_total - 1.0).abs();
            println!(
                "  {:6.3}  {:10.3}   {:16.3e}   {:18.3e}   {:.4} {:.4}",
                t[k], m.collisions_per_particle, rel, rel_total, contacts[k], m.contacts_per_particle
            );
            if m.collisions_per_particle <= upto {
                worst = worst.max(rel);
                worst_total = worst_total.max(rel_total);
            }
        }
        // Open contacts are counted alike: positions agree to about 1e-12
        // here, so a pair would have to sit that close to touching to be
        // counted differently.
        for (k, m) in md.iter().enumerate().filter(|(_, m)| m.collisions_per_particle <= upto) {
            assert_eq!(contacts[k], m.contacts_per_particle, "{}: contacts per particle at t = {}", case.label, t[k]);
        }
        // Step 0: the same numbers summed in another order (round-off).
        assert!((ke[0] / md[0].kinetic - 1.0).abs() < 1e-14, "{}: K(0)", case.label);
        assert!((e_total[0] / md[0].e_total - 1.0).abs() < 1e-14, "{}: E_total(0)", case.label);
        let last = md.iter().rev().find(|m| m.collisions_per_particle <= upto);
        report.push((case.label, worst, worst_total, last.map_or(0.0, |m| m.collisions_per_particle)));
        assert!(
            worst <= tolerance,
            "{}: kinetic energy differs from our MD by {worst:e} relative up to {upto} collisions per particle \
             (tolerance {tolerance:e})",
            case.label
        );
        // U is a function of the positions, which agree as closely as the
        // velocities: the same tolerance.
        assert!(
            worst_total <= tolerance,
            "{}: E_total differs from our MD by {worst_total:e} relative up to {upto} collisions per particle \
             (tolerance {tolerance:e})",
            case.label
        );
        // Momentum stays at round-off (the initial state has zero momentum).
        assert!(column(&r, "momentum_per_particle").iter().all(|&p| p < 1e-12));
    }
    for (label, worst, worst_total, cpp) in report {
        println!(
            "{tag}: {label}: max |K/K_md - 1| = {worst:.2e}, max |E_total/E_total_md - 1| = {worst_total:.2e} up to \
             {cpp:.2} collisions per particle"
        );
    }
}

/// Tolerance: started from bit-identical states with the same integrator
/// and force law, the codes differ from our MD only by round-off (order of
/// the force sums, periodic images as `x + L` ghosts instead of minimum
/// images, `pair granular`'s own arithmetic), about 1e-16 per operation,
/// and the gas is chaotic. Measured here (`--nocapture`; all four runs give
/// the same numbers to two digits): 3D (N = 343) ≤ 1e-12 up to 5.7
/// collisions per particle, 2.8e-12 at 5.9, 1.3e-11 at 6.3; 2D (N = 256)
/// ≤ 2e-12 up to 4.8, 2.5e-11 at 5.1–5.9. Beyond the gate the difference
/// grows about tenfold per 1.5 collisions per particle and passes 1e-9 at
/// about 12 (`divergence_growth_3d`). The bound 1e-9 up to 6 collisions per
/// particle leaves a factor 40 for another state, seed or machine, and
/// still fails at once on a real difference: a step off by one changes K by
/// about 1e-5 here, a `run` per sample interval by 2e-5, a wrong damping
/// option or mass convention by far more.
const TRAJECTORY_TOLERANCE: f64 = 1e-9;

#[test]
fn trajectories_3d_agree_with_our_md() {
    compare::<3>(&scene_3d(), "3D", 6.0, TRAJECTORY_TOLERANCE);
}

#[test]
fn trajectories_2d_agree_with_our_md() {
    compare::<2>(&scene_2d(), "2D", 6.0, TRAJECTORY_TOLERANCE);
}

/// From the soft-thermalized start (`[md] start = "soft-thermalized"`:
/// contacts open at t = 0, each code computes its first forces from the
/// overlaps of the data file) the codes follow our MD as closely as from the
/// shared start; same tolerance and reason as above.
#[test]
fn trajectories_from_a_soft_thermalized_start_agree_with_our_md() {
    fn soft<const D: usize>(scene: &Scene) -> State<D> {
        let contacts = scene.collisions_total(scene.init.thermalize_collisions);
        let s = hardsoft_md::soft_thermalize(&state::<D>(scene), scene.md_config().unwrap(), contacts, 1.0).unwrap();
        assert!(s.contacts_per_particle > 0.0, "contacts open at the start");
        s.state
    }
    let s3 = scene_3d();
    compare_from::<3>(&s3, &soft::<3>(&s3), "3D soft start", 6.0, TRAJECTORY_TOLERANCE);
    let s2 = scene_2d();
    compare_from::<2>(&s2, &soft::<2>(&s2), "2D soft start", 6.0, TRAJECTORY_TOLERANCE);
}

/// How the difference grows beyond the gated range (about 18 collisions per
/// particle); a measurement for the record, not a gate:
/// `cargo test --release --test reference -- --ignored --nocapture`.
#[test]
#[ignore]
fn divergence_growth_3d() {
    let scene = scene_3d_with("time = 3.0", "");
    let s = state::<3>(&scene);
    if !available(ReferenceCode::Lammps) {
        return;
    }
    let r = run(ReferenceCode::Lammps, &scene, &s, &scratch("growth-3d"), &options(PairStyle::GranHooke)).unwrap();
    let md = md_series::<3>(&scene, &s, &r.deck);
    let ke = column(&r, "kinetic_energy");
    for (k, m) in md.iter().enumerate() {
        println!(
            "coll/particle {:7.3}  |K_lammps/K_md - 1| = {:.3e}",
            m.collisions_per_particle,
            (ke[k] / m.kinetic - 1.0).abs()
        );
    }
}

/// A binary head-on collision through each external code gives the target
/// restitution: `K_after / K_before = r²` in the centre-of-mass frame. This
/// catches a wrong damping option (LAMMPS `granular`'s default
/// `viscoelastic` damping gives r ≈ 0.999 for a target of 0.9).
#[test]
fn binary_collision_through_each_code_gives_the_target_restitution() {
    use hardsoft_core::Vector;
    let nu = 2.0 * std::f64::consts::PI / 6.0 / 64.0; // L = 4σ
    for r in [0.9, 0.5] {
        let scene = Scene::from_toml(&format!(
            "dim = 3\nparticles = 2\nvolume_fraction = {nu:?}\nrestitution = {r}\nengines = [\"md\"]\n\
             [stop]\ntime = 1.0\n[md]\ncontact_time = 0.05\nsteps_per_contact = 200\n[output]\nsamples = 2\n\
             spacing = \"linear\"\n"
        ))
        .unwrap();
        let pbox = scene.pbox();
        let mid = 0.5 * pbox.length;
        // Gap 0.5σ closing at speed 1: contact from t = 0.5 to 0.55, long
        // before the pair could meet again through the boundary (t ≈ 2).
        let state = State::<3> {
            pbox,
            diameter: 1.0,
            mass: 1.0,
            time: 0.0,
            positions: vec![Vector::<3>::new(mid - 0.75, mid, mid), Vector::<3>::new(mid + 0.75, mid, mid)],
            velocities: vec![Vector::<3>::new(0.5, 0.0, 0.0), Vector::<3>::new(-0.5, 0.0, 0.0)],
            meta: vec![],
        };
        for case in cases().into_iter().filter(|c| c.options.mpi_ranks == 1) {
            if !available(case.code) {
                continue;
            }
            let out =
                run(case.code, &scene, &state, &scratch(&format!("binary-{r}-{}", case.code.name())), &case.options)
                    .unwrap();
            let k = column(&out, "kinetic_energy");
            let measured = (k[k.len() - 1] / k[0]).sqrt();
            println!("{} r = {r}: effective restitution {measured:.6}", case.label);
            // At 200 steps per contact this first-order scheme lands within
            // about 1e-3 of the target (physics.md: 0.8996–0.9036 at t_c/50,
            // four times coarser); a wrong damping law misses by ≳ 0.1.
            assert!((measured - r).abs() < 5e-3, "{}: r = {r} gives {measured}", case.label);
        }
    }
}

/// The size of the trajectory check: 3D, N = 2197, ν = 0.25, r = 0.9, t_c = 0.05 t_E(0),
/// to t = 0.5 (about 3.5 collisions per particle), and 2D, N = 2197, to
/// t = 2. The acceptance bound is 1e-6; the round-off argument above gives
/// far less (measured: see `--nocapture`), so the bound is 1e-6.
#[test]
fn trajectories_at_2197_particles_agree_to_1e_6() {
    let text = |dim: usize, time: f64| {
        format!(
            "dim = {dim}\nparticles = 2197\nvolume_fraction = 0.25\nrestitution = 0.9\nseed = 3\n\
             engines = [\"md\", \"lammps\", \"liggghts\"]\n[init]\nthermalize_collisions = 20\n\
             [stop]\ntime = {time}\n[md]\ntau_c0 = 0.05\n[output]\nsamples = 6\nspacing = \"linear\"\n"
        )
    };
    compare::<3>(&Scene::from_toml(&text(3, 0.5)).unwrap(), "3D N=2197", f64::INFINITY, 1e-6);
    compare::<2>(&Scene::from_toml(&text(2, 2.0)).unwrap(), "2D N=2197", f64::INFINITY, 1e-6);
}

/// Long run, statistical agreement: 3D, N = 2197, ν = 0.25,
/// r = 0.99, τ_c(0) = 0.3, to τ = 3, 4 replicas, our MD and LAMMPS
/// `gran/hooke` from the same initial states, through `hardsoft run`. By
/// τ = 3 (≈ 400 collisions per particle) the chaotic trajectories have long
/// decorrelated, so this is a test of the ensembles: at every sampled time
/// the paired difference of E over replicas is tested against zero
/// (Student t, 3 degrees of freedom), Bonferroni-corrected over the sampled
/// times, at the 1 % family-wise level.
#[test]
fn long_run_md_and_lammps_agree_statistically() {
    use hardsoft_series::Series;
    use statrs::distribution::{ContinuousCDF, StudentsT};
    if !available(ReferenceCode::Lammps) {
        return;
    }
    let scene = Scene::from_toml(
        "dim = 3\nparticles = 2197\nvolume_fraction = 0.25\nrestitution = 0.99\nreplicas = 4\n\
         engines = [\"md\", \"lammps\"]\n[stop]\ntau = 3.0\n[md]\ntau_c0 = 0.3\n[output]\nsamples = 13\n",
    )
    .unwrap();
    let dir = scratch("long-run");
    let opts = hardsoft_runner::run::RunOptions {
        force: true,
        rerun_references: true,
        ..hardsoft_runner::run::RunOptions::new(dir.clone())
    };
    hardsoft_runner::run::run("long-run", &scene, &opts).unwrap();
    let read = |k: usize, f: &str| Series::read(&dir.join(format!("replicas/{k}/{f}"))).unwrap();
    let (md, lmp): (Vec<Series>, Vec<Series>) = (0..4).map(|k| (read(k, "md.csv"), read(k, "lammps.csv"))).unzip();
    let rows = md[0].col("E").unwrap().len();
    let t3 = StudentsT::new(0.0, 1.0, 3.0).unwrap();
    let mut worst_p: f64 = 1.0;
    for row in 1..rows {
        let d: Vec<f64> = (0..4).map(|k| md[k].col("E").unwrap()[row] - lmp[k].col("E").unwrap()[row]).collect();
        let mean = d.iter().sum::<f64>() / 4.0;
        let se = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0 / 4.0).sqrt();
        let p = if se > 0.0 { 2.0 * (1.0 - t3.cdf((mean / se).abs())) } else { 1.0 };
        let e = md[0].col("E").unwrap()[row];
        println!(
            "tau = {:.3}: E_md − E_lammps = {mean:+.3e} ± {se:.1e} (E ≈ {e:.4}), p = {p:.3}",
            md[0].col("tau").unwrap()[row]
        );
        worst_p = worst_p.min(p);
    }
    let family = (worst_p * (rows - 1) as f64).min(1.0);
    println!("Bonferroni-corrected smallest p over {} times: {family:.3}", rows - 1);
    assert!(family > 0.01, "MD and LAMMPS ensembles differ: corrected p = {family}");
}
