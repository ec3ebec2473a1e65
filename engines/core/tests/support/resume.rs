//! Checkpoint round trips of an engine, shared by the ED and MD engines'
//! `tests/checkpoint.rs` (included there with `#[path]`; core's own tests
//! do not use it).

use hardsoft_core::{Checkpoint, Engine, Target};

/// The engine's snapshot, as a checkpoint file holds it.
pub fn snapshot<E: Checkpoint>(e: &E) -> Vec<u8> {
    e.sealed()
}

/// The engine read back from a snapshot.
pub fn restore<E: Checkpoint>(file: &[u8]) -> E {
    E::from_sealed(file).expect("a whole snapshot of this engine")
}

/// Advances `engine` to `target` in chunks of `chunk`, then `grow(chunk)`,
/// … events or steps, and after each chunk replaces it by its restored
/// snapshot (which must save the same bytes again).
pub fn advance_through_files<const D: usize, E: Engine<D> + Checkpoint>(
    mut engine: E,
    target: Target,
    mut chunk: u64,
    grow: impl Fn(u64) -> u64,
) -> E {
    loop {
        let done = engine.advance_some(target, chunk).unwrap();
        let file = snapshot(&engine);
        engine = restore(&file);
        assert_eq!(snapshot(&engine), file, "a restored engine saves the same bytes");
        if done {
            return engine;
        }
        chunk = grow(chunk);
    }
}

/// Advances `whole` to `target` in one go and `resumed` there through
/// files ([`advance_through_files`]); the two must then be the same engine
/// to the bit.
pub fn advance_both<const D: usize, E: Engine<D> + Checkpoint>(
    whole: &mut E,
    resumed: E,
    target: Target,
    chunk: u64,
    grow: impl Fn(u64) -> u64,
) -> E {
    whole.advance(target).unwrap();
    let resumed = advance_through_files(resumed, target, chunk, grow);
    assert!(snapshot(&resumed) == snapshot(whole), "{D}D, {target:?}: the resumed engine differs");
    assert_eq!(resumed.kinetic_energy().to_bits(), whole.kinetic_energy().to_bits());
    resumed
}
