//! Fuzz target: the scene reader on arbitrary bytes. A crash is a panic, an abort (a refused
//! allocation), a timeout, or a broken promise of `tests/promises/mod.rs` (an accepted input
//! with values the reader promises never to return, or an error that does not name the file).
#![no_main]

#[path = "../../crates/metasurf-core/tests/promises/mod.rs"]
mod promises;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let (_, Some(p)) = promises::Reader::Scene.parse(data, "fuzz.toml") {
        panic!("{}: {}", p.class, p.detail);
    }
});
