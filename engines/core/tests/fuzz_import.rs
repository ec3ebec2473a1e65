//! Property tests of the three importers of starting configurations
//! (extended XYZ, LAMMPS data, LAMMPS/LIGGGHTS dump): 10^4 mutated and
//! truncated files each. Every one is read or refused with a message,
//! never a panic; what is read is checked against a scene without a panic;
//! and no file makes the reader allocate more than a bounded multiple of
//! its own size (a declared count is never trusted to size an
//! allocation), measured by a counting allocator on the test's thread.

use hardsoft_core::import::{self, check_overlaps};
use hardsoft_core::xyz::Snapshot;
use hardsoft_core::{Scene, State, Vector};
use proptest::prelude::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

mod common;
use common::{apply, mutation_with};

const CASES: u32 = 10_000;

/// The system allocator, counting the bytes live on each thread and their
/// peak.
struct Counting;

thread_local! {
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn count(delta: isize) {
    let _ = LIVE.try_with(|l| {
        let now = l.get().saturating_add_signed(delta);
        l.set(now);
        let _ = PEAK.try_with(|p| p.set(p.get().max(now)));
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size() as isize);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count(-(layout.size() as isize));
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size as isize - layout.size() as isize);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Bytes allocated at the peak of `f` beyond what was live before it.
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(before));
    let out = f();
    (out, PEAK.with(Cell::get) - before)
}

/// Bound on what reading a file of `len` bytes may allocate: the lines
/// split out (16 bytes a line), tokens per row (a `Vec<String>` of about
/// 40 bytes a token), the particles' arrays and the state (about 150
/// bytes a particle, which takes at least 6 bytes of text), and 1 MiB of
/// fixed overhead. A declared count of 10^11 atoms would need terabytes.
fn allocation_bound(len: usize) -> usize {
    200 * len + (1 << 20)
}

fn config() -> ProptestConfig {
    common::config(CASES)
}

fn scene(n: usize) -> Scene {
    Scene::from_toml(&format!(
        "dim = 3\nparticles = {n}\nvolume_fraction = 0.1\nrestitution = 0.9\nengines = [\"ed\"]\n[stop]\ntau = 1.0\n"
    ))
    .expect("a valid scene")
}

/// `n` particles anywhere in the scene's box, velocities from an LCG.
fn state(n: usize, seed: u64) -> State<3> {
    let s = scene(n);
    let l = s.pbox().length;
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    State {
        pbox: s.pbox(),
        diameter: 1.0,
        mass: 1.0,
        time: 0.0,
        positions: (0..n).map(|_| Vector::<3>::new(l * next(), l * next(), l * next())).collect(),
        velocities: (0..n).map(|_| Vector::<3>::new(next() - 0.5, next() - 0.5, next() - 0.5)).collect(),
        meta: vec!["fuzz=1".into()],
    }
}

/// Two frames of extended XYZ (the state, then its mirror image).
fn extxyz_text(s: &State<3>) -> String {
    let rates = vec![0.5; s.len()];
    let mut mirrored = s.clone();
    for x in &mut mirrored.positions {
        x[0] = s.pbox.length - x[0];
    }
    let info = [("rate_window", "0.5".to_string())];
    Snapshot::from_state(s, 0.5, &rates, &info).to_text_with_time_key("Time")
        + &Snapshot::from_state(&mirrored, 1.0, &rates, &info).to_text_with_time_key("Time")
}

/// A data file as LAMMPS' write_data writes it (image flags), with a
/// hardsoft meta comment.
fn data_text(s: &State<3>) -> String {
    let l = s.pbox.length;
    let mut t = format!("LAMMPS data file\n# hardsoft meta fuzz=1\n\n{} atoms\n1 atom types\n\n", s.len());
    for a in ["x", "y", "z"] {
        t.push_str(&format!("0 {l:?} {a}lo {a}hi\n"));
    }
    t.push_str("\nAtoms # sphere\n\n");
    for (i, x) in s.positions.iter().enumerate().rev() {
        t.push_str(&format!("{} 1 1 1.9 {:?} {:?} {:?} 0 0 0\n", i + 1, x[0], x[1], x[2]));
    }
    t.push_str("\nVelocities\n\n");
    for (i, v) in s.velocities.iter().enumerate() {
        t.push_str(&format!("{} {:?} {:?} {:?} 0 0 0\n", i + 1, v[0], v[1], v[2]));
    }
    t
}

/// Two dump frames, the first with `ITEM: TIME`.
fn dump_text(s: &State<3>) -> String {
    let l = s.pbox.length;
    let mut t = String::new();
    for step in [0, 100] {
        if step == 0 {
            t.push_str("ITEM: TIME\n0.0\n");
        }
        t.push_str(&format!(
            "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS pp pp pp\n0 {l:?}\n0 {l:?}\n0 {l:?}\n\
             ITEM: ATOMS id type x y z vx vy vz radius\n",
            s.len()
        ));
        for (i, (x, v)) in s.positions.iter().zip(&s.velocities).enumerate() {
            t.push_str(&format!("{} 1 {:?} {:?} {:?} {:?} {:?} {:?} 0.5\n", i + 1, x[0], x[1], x[2], v[0], v[1], v[2]));
        }
    }
    t
}

/// Reads `text` (frame `frame`) and checks it against the scene of `n`
/// particles: a value or a message, within the allocation bound.
fn check(text: &str, frame: Option<usize>, n: usize) -> Result<(), TestCaseError> {
    let sc = scene(n);
    let (result, peak) = peak_of(|| {
        import::read(text, frame).map(|c| {
            let state = c.to_state::<3>(&sc);
            if let Ok((s, _)) = &state {
                let _ = check_overlaps(s, &sc);
            }
            (c.positions.len(), state.map(|(s, _)| s))
        })
    });
    prop_assert!(peak <= allocation_bound(text.len()), "{peak} bytes for a file of {} bytes", text.len());
    match result {
        Ok((rows, state)) => {
            prop_assert!(rows <= text.lines().count());
            match state {
                Ok(s) => {
                    let l = s.pbox.length;
                    prop_assert_eq!(s.len(), n);
                    prop_assert!(s.positions.iter().all(|x| x.iter().all(|c| (0.0..l).contains(c))));
                    prop_assert!(s.velocities.iter().all(|v| v.iter().all(|c| c.is_finite())));
                }
                Err(e) => prop_assert!(!e.to_string().trim().is_empty()),
            }
        }
        Err(e) => prop_assert!(!e.to_string().trim().is_empty()),
    }
    Ok(())
}

fn frame_choice() -> impl Strategy<Value = Option<usize>> {
    prop_oneof![Just(None), Just(Some(0)), Just(Some(1)), Just(Some(7))]
}

/// The counter sees what the bound is about: a reader that trusted a
/// declared count of 10^8 particles would exceed it.
#[test]
fn the_counter_catches_an_allocation_from_a_declared_count() {
    let text = dump_text(&state(3, 1));
    let ((), small) = peak_of(|| drop(import::read(&text, None)));
    assert!(small > 0 && small <= allocation_bound(text.len()), "{small}");
    let declared = 100_000_000usize;
    let (v, big) = peak_of(|| Vec::<[f64; 3]>::with_capacity(declared));
    drop(v);
    assert!(big > allocation_bound(text.len()), "{big}");
}

/// The unchanged files read back to the state they were made from.
#[test]
fn unchanged_files_give_the_state_bit_for_bit() {
    let s = state(9, 4);
    let sc = scene(9);
    for (text, frame) in [(extxyz_text(&s), Some(0)), (data_text(&s), None), (dump_text(&s), None)] {
        let (back, how) = import::read(&text, frame).unwrap().to_state::<3>(&sc).unwrap();
        assert_eq!((back.positions.clone(), back.velocities.clone()), (s.positions.clone(), s.velocities.clone()));
        assert!(!how.velocities_drawn);
    }
    // The data file's meta comment becomes the state's meta line.
    let (back, _) = import::read(&data_text(&s), None).unwrap().to_state::<3>(&sc).unwrap();
    assert_eq!(back.meta, ["fuzz=1"]);
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mutated_extxyz_is_read_or_refused(
        n in 2usize..10,
        seed in any::<u64>(),
        frame in frame_choice(),
        m in mutation_with(&["99999999999", "18446744073709551615", "0", "-1", "", "X nan 0 0 0 0 0 0 0",
            "Lattice=\"1 0 0 0 1 0 0 0 1\" Properties=pos:R:3", "Properties=species:S:1:pos:R:3:velo:R:2"]),
    ) {
        check(&apply(&extxyz_text(&state(n, seed)), &m), frame, n)?;
    }

    #[test]
    fn mutated_lammps_data_is_read_or_refused(
        n in 2usize..10,
        seed in any::<u64>(),
        frame in frame_choice(),
        m in mutation_with(&["99999999999 atoms", "18446744073709551615 atoms", "Atoms # atomic", "Velocities",
            "1 1 1 1 nan 0 0", "0 1 0 1 0 1 xy xz yz", "0 inf xlo xhi", "1 0 0 0 0 0 0", "Masses", ""]),
    ) {
        check(&apply(&data_text(&state(n, seed)), &m), frame, n)?;
    }

    #[test]
    fn mutated_lammps_dumps_are_read_or_refused(
        n in 2usize..10,
        seed in any::<u64>(),
        frame in frame_choice(),
        m in mutation_with(&["99999999999", "18446744073709551615", "ITEM: TIMESTEP", "ITEM: NUMBER OF ATOMS",
            "ITEM: ATOMS id x y z", "ITEM: ATOMS id xs ys zs vx vy", "ITEM: BOX BOUNDS xy xz yz pp pp pp",
            "ITEM: TIME", "0 1e308", ""]),
    ) {
        check(&apply(&dump_text(&state(n, seed)), &m), frame, n)?;
    }
}

/// Found by the fuzz test: a coordinate of 1e300 was read, and its particle
/// landed outside [0, L) (`x − L⌊x/L⌋` is round-off there, and `x` minus
/// the origin may overflow). Such positions are refused, naming the
/// particle and axis; unwrapped positions a few sides out are wrapped in.
#[test]
fn far_positions_are_refused_and_unwrapped_ones_wrapped() {
    let sc = scene(5);
    let mut s = state(5, 3);
    let l = s.pbox.length;
    for far in [1e300, -1e300, 1.5e6 * l] {
        let mut bad = s.clone();
        bad.positions[2][1] = far;
        let c = import::read(&dump_text(&bad), None).expect("a well-formed dump");
        let e = c.to_state::<3>(&sc).expect_err("a position far from the box").to_string();
        assert!(e.contains("particle 2") && e.contains("has y ="), "{e}");
    }
    let original = s.positions[4][0];
    s.positions[4][0] += 3.0 * l;
    s.positions[1][2] -= 2.0 * l;
    let c = import::read(&dump_text(&s), None).expect("a well-formed dump");
    let (read, _) = c.to_state::<3>(&sc).expect("unwrapped positions a few sides out");
    // The shift by 3L and back costs at most an ulp of 4L.
    assert!((read.positions[4][0] - original).abs() <= 4.0 * l * f64::EPSILON, "{}", read.positions[4][0]);
    assert!(read.positions.iter().all(|x| x.iter().all(|c| (0.0..l).contains(c))));
}
