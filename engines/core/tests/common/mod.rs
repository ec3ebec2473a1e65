//! What the property tests of the readers share: mutations of a valid
//! file (truncation, a changed byte, a line deleted, repeated or replaced).
#![allow(dead_code)]

use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// The property tests' configuration: `cases` inputs drawn from a fixed
/// seed, so that every run (CI's too) tries the same inputs and a failure
/// is one a rerun shows again; `PROPTEST_RNG_SEED` draws other ones.
pub fn config(cases: u32) -> ProptestConfig {
    let base = ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() };
    if std::env::var_os("PROPTEST_RNG_SEED").is_some() {
        return base;
    }
    ProptestConfig { rng_seed: RngSeed::Fixed(0x6861_7264_736f_6674), ..base }
}

/// One of `values`, as a string; with the weight of one arm per value
/// among the arms of a `prop_oneof!`.
pub fn one_of(values: &[&'static str]) -> (u32, impl Strategy<Value = String>) {
    (values.len() as u32, prop::sample::select(values.to_vec()).prop_map(str::to_string))
}

#[derive(Clone, Debug)]
pub enum Mutation {
    Truncate(usize),
    Flip(usize, u8),
    DeleteLine(usize),
    DuplicateLine(usize),
    ReplaceLine(usize, String),
}

/// Mutations whose replaced lines are drawn from `lines` (the format's
/// own hostile lines) or printable noise.
pub fn mutation_with(lines: &[&'static str]) -> impl Strategy<Value = Mutation> {
    let (weight, fixed) = one_of(lines);
    prop_oneof![
        (0usize..10_000).prop_map(Mutation::Truncate),
        (0usize..10_000, 0u8..128).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (0usize..40).prop_map(Mutation::DeleteLine),
        (0usize..40).prop_map(Mutation::DuplicateLine),
        (0usize..40, prop_oneof![weight => fixed, 1 => "[ -~]{0,40}"]).prop_map(|(i, l)| Mutation::ReplaceLine(i, l)),
    ]
}

pub fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len();
    match m {
        Mutation::Truncate(i) => text.chars().take(i % (text.len() + 1)).collect(),
        Mutation::Flip(i, b) => {
            let mut bytes = text.as_bytes().to_vec();
            let i = i % bytes.len();
            bytes[i] = *b;
            String::from_utf8_lossy(&bytes).into_owned()
        }
        Mutation::DeleteLine(i) => {
            lines.remove(i % n);
            lines.join("\n") + "\n"
        }
        Mutation::DuplicateLine(i) => {
            let l = lines[i % n].clone();
            lines.insert(i % n, l);
            lines.join("\n") + "\n"
        }
        Mutation::ReplaceLine(i, l) => {
            lines[i % n] = l.clone();
            lines.join("\n") + "\n"
        }
    }
}
