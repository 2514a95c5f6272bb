//! The `open` fuzz target's per-input logic (`fuzz/fuzz_targets/open_input.rs`) compiled on stable
//! and run over the seed corpus and its single-byte mutations.

#[path = "../../../fuzz/fuzz_targets/open_input.rs"]
mod open_input;

#[test]
fn the_fuzz_target_accepts_its_seed_corpus_and_survives_every_byte_overwrite() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz/corpus/open");
    let mut seeds = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let bytes = std::fs::read(entry.unwrap().path()).unwrap();
        assert!(pnd_format::Mixture::from_bytes("seed", &bytes, &Default::default()).is_ok());
        for i in 0..bytes.len() {
            for v in [0u8, 0xff, bytes[i].wrapping_add(1)] {
                let mut b = bytes.clone();
                b[i] = v;
                open_input::run(&b);
            }
        }
        seeds += 1;
    }
    assert!(seeds > 0);
}
