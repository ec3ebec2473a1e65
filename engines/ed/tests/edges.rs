//! Dense starts for any count, and the inelastic-collapse guard.
mod common;
use hardsoft_core::{Engine, EngineError, Target};
use hardsoft_ed::{init::initial_state, EdConfig, EdEngine};

fn dense_start(dim: usize, n: usize, nu: f64) -> Result<(f64, String), String> {
    let scene = common::scene(dim, n, nu, 1.0, 5, 20.0);
    let done = |r: Result<(f64, hardsoft_ed::init::Preparation), EngineError>| {
        r.map(|(o, p)| (o, format!("{} compressed from {:?}", p.lattice, p.compressed_from))).map_err(|e| e.to_string())
    };
    if dim == 2 {
        done(initial_state::<2>(&scene.init_config(), &mut |_, _| true).map(|(s, p)| (s.max_overlap(), p)))
    } else {
        done(initial_state::<3>(&scene.init_config(), &mut |_, _| true).map(|(s, p)| (s.max_overlap(), p)))
    }
}

#[test]
fn dense_starts_for_awkward_counts() {
    // ν up to 0.80 (2D) and 0.60 (3D) for counts that fill no lattice.
    for (dim, nu) in [(2usize, 0.80), (3, 0.60)] {
        for n in [65usize, 500, 1001, 2001] {
            let (overlap, how) = dense_start(dim, n, nu).unwrap();
            println!("{dim}D n={n} nu={nu}: {how}, overlap {overlap:.1e}");
            // Round-off only: contacts are resolved at σ.
            assert!(overlap < 1e-9, "{dim}D n={n}: overlap {overlap}");
        }
    }
}

/// `[init] lattice = "compressed"` grows a fluid from ν = 0.3 even where a
/// lattice fits; `"crystal"` keeps the close-packed lattice where the square
/// one fits; neither leaves an overlap.
#[test]
fn compressed_and_crystal_starts() {
    for (dim, nu) in [(2usize, 0.6), (3, 0.45)] {
        let mut scene = common::scene(dim, 500, nu, 1.0, 5, 20.0);
        scene.init.lattice = hardsoft_core::scene::StartLattice::Compressed;
        let cfg = scene.init_config();
        assert_eq!(cfg.compress_from, Some(0.3));
        let (overlap, how) = if dim == 2 {
            let (s, p) = initial_state::<2>(&cfg, &mut |_, _| true).unwrap();
            (s.max_overlap(), p)
        } else {
            let (s, p) = initial_state::<3>(&cfg, &mut |_, _| true).unwrap();
            (s.max_overlap(), p)
        };
        assert!(overlap < 1e-9, "{dim}D: overlap {overlap}");
        let from = how.compressed_from.expect("compressed");
        assert!((from - 0.3).abs() < 1e-9, "{dim}D: from {from}");
        scene.init.lattice = hardsoft_core::scene::StartLattice::Crystal;
        let lattice = if dim == 2 {
            initial_state::<2>(&scene.init_config(), &mut |_, _| true).unwrap().1.lattice
        } else {
            initial_state::<3>(&scene.init_config(), &mut |_, _| true).unwrap().1.lattice
        };
        assert!(lattice.starts_with(if dim == 2 { "hexagonal" } else { "fcc" }), "{dim}D: {lattice}");
    }
}

#[test]
fn impossible_tiny_dense_starts_are_refused_clearly() {
    // Three disks cannot fill 80 % of a periodic square: the compression
    // jams, and the message says where.
    for (dim, n, nu) in [(2usize, 3usize, 0.80), (2, 7, 0.8), (3, 3, 0.6), (3, 9, 0.6)] {
        match dense_start(dim, n, nu) {
            Ok((overlap, how)) => {
                println!("{dim}D n={n} nu={nu}: {how}");
                assert!(overlap < 1e-9);
            }
            Err(e) => {
                println!("{dim}D n={n} nu={nu}: {e}");
                assert!(e.contains("could not be reached") && e.contains("jammed near"), "{e}");
            }
        }
    }
}

#[test]
fn inelastic_collapse_is_caught_and_tc_prevents_it() {
    // Dense, strongly dissipative 2D gas without TC: collapses quickly.
    let scene = common::scene(2, 400, 0.5, 0.1, 2, 20.0);
    let s0 = common::start::<2>(&scene);
    let mut ed = EdEngine::new(&s0, EdConfig { restitution: 0.1, contact_time: 0.0, contact_stats: None }).unwrap();
    match ed.advance(Target::Time(1e3)) {
        Err(EngineError::InelasticCollapse { time, detail }) => {
            println!("collapse at t = {time}: {detail}");
            assert!(detail.contains("contact_time"), "must suggest a t_c: {detail}");
            assert!(detail.contains("particles"), "must name the particles: {detail}");
        }
        other => panic!("expected a collapse, got {other:?} after {} collisions", ed.collisions()),
    }
    // The same gas with the TC model runs through to a long time.
    let tc = 1e-4 * scene.enskog_time0();
    let mut ed = EdEngine::new(&s0, EdConfig { restitution: 0.1, contact_time: tc, contact_stats: None }).unwrap();
    ed.advance(Target::Collisions(400 * 200)).unwrap();
    assert!(ed.counters().tc_elastic > 0);
}

/// Boxes of fewer than four cells per side use one cell and all 3^D
/// images; particles must be rescanned as they move, else a collision with
/// a farther image is missed and the run never ends (found by the stress
/// suite: N = 2 at ν = 0.2 and N = 8 at ν = 0.25 hung). 10^5 elastic
/// collisions now finish with the energy kept to round-off (1e-15 of the
/// pair's energy per collision, summed).
#[test]
fn one_cell_boxes_keep_finding_collisions() {
    for (n, nu) in [(2usize, 0.2), (8, 0.25)] {
        let scene = hardsoft_core::Scene::from_toml(&format!(
            "dim = 3\nparticles = {n}\nvolume_fraction = {nu}\nrestitution = 1.0\n[init]\nthermalize_collisions = 20\n\
             [stop]\ncollisions = 1\n"
        ))
        .unwrap();
        let (state, _) = hardsoft_ed::init::initial_state::<3>(&scene.init_config(), &mut |_, _| true).unwrap();
        let mut ed = hardsoft_ed::EdEngine::new(
            &state,
            hardsoft_ed::EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None },
        )
        .unwrap();
        use hardsoft_core::Engine;
        let e0 = ed.kinetic_energy();
        ed.advance(hardsoft_core::Target::Collisions(100_000)).unwrap();
        let drift = (ed.kinetic_energy() / e0 - 1.0).abs();
        assert!(drift < 1e-15 * 1e5 * 2.0 / n as f64 + 1e-14, "N = {n}: drift {drift}");
        assert!(ed.max_overlap() < 1e-9, "N = {n}: overlap {}", ed.max_overlap());
    }
}

/// Boxes of three cells per side (3σ ≤ L < 4σ): the neighbour cells reach
/// two widths, more than L/2, so a pair could switch to the image it meets
/// through without any event. Before the fix these ran with overlaps up to
/// 0.87σ (N = 3–5 at ν = 0.05 in 3D); now they use the one-cell scheme. The
/// overlap is checked every 500 collisions over 10^5.
#[test]
fn three_cell_boxes_never_let_spheres_overlap() {
    for (dim, n, nu) in [(3usize, 3usize, 0.05), (3, 4, 0.05), (3, 5, 0.05), (2, 3, 0.2)] {
        let scene = hardsoft_core::Scene::from_toml(&format!(
            "dim = {dim}\nparticles = {n}\nvolume_fraction = {nu}\nrestitution = 1.0\n[init]\n\
             thermalize_collisions = 20\n[stop]\ncollisions = 1\n"
        ))
        .unwrap();
        let worst = if dim == 3 { worst_overlap::<3>(&scene) } else { worst_overlap::<2>(&scene) };
        assert!(worst < 1e-9, "{dim}D N = {n}: overlap {worst}");
    }
}

/// The largest overlap seen every 500 of 10^5 elastic collisions, in a box
/// that must be three cells wide.
fn worst_overlap<const D: usize>(scene: &hardsoft_core::Scene) -> f64 {
    use hardsoft_core::Engine;
    let (s, _) = hardsoft_ed::init::initial_state::<D>(&scene.init_config(), &mut |_, _| true).unwrap();
    let l = s.pbox.length;
    assert!((3.0..4.0).contains(&l), "{D}D N = {}: L = {l} is not a three-cell box", s.len());
    let cfg = hardsoft_ed::EdConfig { restitution: 1.0, contact_time: 0.0, contact_stats: None };
    let mut ed = hardsoft_ed::EdEngine::new(&s, cfg).unwrap();
    (1..=200u64)
        .map(|k| {
            ed.advance(hardsoft_core::Target::Collisions(500 * k)).unwrap();
            ed.max_overlap()
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// A gas at rest has no next event: advancing it by collisions stops with
/// that diagnosis instead of taking the empty queue's `∞` as an event
/// (it looped for ever), and advancing it in time leaves it where it is.
#[test]
fn a_gas_at_rest_stops_with_a_diagnosis() {
    let scene = common::scene(3, 64, 0.1, 0.9, 5, 0.0);
    let mut state = common::start::<3>(&scene);
    state.velocities.iter_mut().for_each(|v| *v = hardsoft_core::Vector::<3>::zeros());
    let config = EdConfig { restitution: 0.9, contact_time: 0.0, contact_stats: None };
    let mut ed = EdEngine::<3>::new(&state, config).unwrap();
    let e = ed.advance(Target::Collisions(1)).expect_err("no collision can happen").to_string();
    assert!(e.contains("every particle is at rest"), "{e}");
    let mut ed = EdEngine::<3>::new(&state, config).unwrap();
    ed.advance(Target::Time(5.0)).unwrap();
    assert_eq!(ed.time(), 5.0);
    assert!(ed.state().positions == state.positions, "a gas at rest does not move");
    assert_eq!(ed.collisions(), 0);
}
