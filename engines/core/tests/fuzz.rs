//! Property tests of the two readers that take text from users: the scene
//! parser and the initial-state reader (bad input must be refused). Arbitrary
//! text never panics and always gives either a value or an error message;
//! a state file changed after it was written is refused by its checksum.
//! 10^4 generated inputs per property.

use hardsoft_core::state::sha256_hex;
use hardsoft_core::{PeriodicBox, Scene, State, Vector};
use proptest::prelude::*;

mod common;
use common::{apply, mutation_with, one_of, Mutation};

const CASES: u32 = 10_000;

fn config() -> ProptestConfig {
    common::config(CASES)
}

/// Scene keys with values from a grammar that mixes valid, out-of-range,
/// wrongly typed and non-finite entries, so that most inputs get past the
/// TOML syntax and reach the validation.
fn scene_text() -> impl Strategy<Value = String> {
    let (weight, fixed) =
        one_of(&["0", "-1", "1e308", "nan", "inf", "-inf", "\"text\"", "[0.1, 0.3]", "[]", "18446744073709551615"]);
    let number = prop_oneof![
        weight => fixed,
        1 => (-1e3f64..1e3).prop_map(|x| format!("{x:?}")),
        1 => (0.0f64..1.0).prop_map(|x| format!("{x:?}")),
        1 => (0u64..100_000).prop_map(|n| n.to_string()),
    ];
    let top = prop::sample::select(vec![
        "dim",
        "particles",
        "volume_fraction",
        "restitution",
        "seed",
        "temperature",
        "diameter",
        "mass",
        "replicas",
    ]);
    let section = prop::sample::select(vec![
        ("stop", "tau"),
        ("stop", "time"),
        ("stop", "collisions"),
        ("ed", "contact_time"),
        ("ed", "tau_c0"),
        ("md", "tau_c0"),
        ("md", "contact_time"),
        ("md", "steps_per_contact"),
        ("md", "dt"),
        ("md", "max_overlap"),
        ("init", "thermalize_collisions"),
        ("output", "samples"),
        ("liggghts", "mpi_ranks"),
        ("lammps", "mpi_ranks"),
    ]);
    let engines = prop::sample::subsequence(vec!["\"ed\"", "\"md\"", "\"lammps\"", "\"liggghts\"", "\"x\""], 0..=4);
    (
        prop::collection::vec((top, number.clone()), 0..10),
        prop::collection::vec((section, number), 0..8),
        engines,
        any::<bool>(),
    )
        .prop_map(|(tops, secs, engines, with_engines)| {
            let mut s = String::new();
            for (k, v) in tops {
                s.push_str(&format!("{k} = {v}\n"));
            }
            if with_engines {
                s.push_str(&format!("engines = [{}]\n", engines.join(", ")));
            }
            let mut secs = secs;
            secs.sort_by_key(|((sec, _), _)| *sec);
            let mut current = "";
            for ((sec, k), v) in secs {
                if sec != current {
                    s.push_str(&format!("[{sec}]\n"));
                    current = sec;
                }
                s.push_str(&format!("{k} = {v}\n"));
            }
            s
        })
}

/// A valid scene with some fields replaced by generated ones: deep inputs
/// whose errors come from the range checks.
fn near_valid_scene() -> impl Strategy<Value = String> {
    let base = "dim = 3\nparticles = 512\nvolume_fraction = 0.25\nrestitution = 0.9\nengines = [\"ed\", \"md\"]\n\
                [stop]\ntau = 1.0\n[ed]\ntau_c0 = 0.01\n[md]\ntau_c0 = 0.01\n[output]\nsamples = 20\n";
    let lines: Vec<String> = base.lines().map(str::to_string).collect();
    (prop::collection::vec((0..lines.len(), "[ -~]{0,24}"), 1..4), Just(lines)).prop_map(|(edits, mut lines)| {
        for (i, text) in edits {
            if let Some((k, _)) = lines[i].clone().split_once(" = ") {
                lines[i] = format!("{k} = {text}");
            } else {
                lines[i] = text;
            }
        }
        lines.join("\n") + "\n"
    })
}

fn check_scene(text: &str) {
    match Scene::from_toml(text) {
        Ok(s) => {
            // Whatever the parser accepts is a scene the program can run:
            // it validates again and survives its own round trip.
            s.validate().expect("an accepted scene validates");
            let again = Scene::from_toml(&s.to_toml()).expect("to_toml of an accepted scene parses");
            assert_eq!(again.to_toml(), s.to_toml());
            assert!(s.particles >= 2 && (s.dim == 2 || s.dim == 3));
            assert!(s.volume_fraction > 0.0 && s.volume_fraction < 1.0);
            assert!((0.0..=1.0).contains(&s.restitution));
        }
        Err(e) => assert!(!e.to_string().trim().is_empty(), "empty message for {text:?}"),
    }
}

fn small_state(n: usize, seed: u64) -> State<3> {
    // Positions on a line, velocities from a simple LCG: the reader does not
    // care about physics, only about the format.
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let positions = (0..n).map(|i| Vector::<3>::new(i as f64 * 1.5, 0.5, 0.5)).collect();
    let velocities = (0..n).map(|_| Vector::<3>::new(next(), next(), next())).collect();
    State {
        pbox: PeriodicBox::new(1.5 * n as f64 + 2.0),
        diameter: 1.0,
        mass: 1.0,
        time: 0.0,
        positions,
        velocities,
        meta: vec!["fuzz".into()],
    }
}

/// Replaces the checksum line so that the body itself gets parsed.
fn with_valid_checksum(body: &str) -> String {
    format!("{body}sha256 {}\n", sha256_hex(body.as_bytes()))
}

fn mutation() -> impl Strategy<Value = Mutation> {
    mutation_with(&[
        "particles 18446744073709551615",
        "particles 99999999999",
        "dim 2",
        "diameter inf",
        "mass -0",
        "box_length nan",
        "data",
        "",
    ])
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_text_is_never_a_panic(text in "\\PC{0,300}") {
        check_scene(&text);
    }

    #[test]
    fn generated_scenes_are_accepted_or_refused_with_a_message(text in scene_text()) {
        check_scene(&text);
    }

    #[test]
    fn edited_valid_scenes_are_accepted_or_refused_with_a_message(text in near_valid_scene()) {
        check_scene(&text);
    }

    /// A changed file keeps its old checksum line and is refused; with the
    /// checksum made to fit, the body parser itself answers without panicking.
    #[test]
    fn changed_state_files_are_refused_and_never_panic(n in 2usize..12, seed in any::<u64>(), m in mutation()) {
        let text = small_state(n, seed).to_text();
        let changed = apply(&text, &m);
        let back = State::<3>::from_text(&changed, "fuzz");
        if changed == text {
            prop_assert!(back.is_ok());
        } else if changed.trim_end() != text.trim_end() {
            let err = back.expect_err("a changed state file must be refused").to_string();
            prop_assert!(!err.is_empty());
        }
        // The body as changed, with a fitting checksum.
        if let Some(end) = changed.rfind("sha256 ") {
            let body = &changed[..end];
            if body.ends_with('\n') {
                match State::<3>::from_text(&with_valid_checksum(body), "fuzz") {
                    Ok(s) => prop_assert!(!s.is_empty() && s.diameter.is_finite() && s.mass.is_finite()),
                    Err(e) => prop_assert!(!e.to_string().is_empty()),
                }
            }
        }
    }
}

#[test]
fn unchanged_state_round_trips_bitwise() {
    let s = small_state(7, 3);
    let back = State::<3>::from_text(&s.to_text(), "x").unwrap();
    assert_eq!(back.to_text(), s.to_text());
}
