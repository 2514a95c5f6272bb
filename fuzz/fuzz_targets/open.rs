//! Fuzz target: `Mixture::from_bytes` (all of `Mixture::open`'s validation) on arbitrary bytes.

#![no_main]

mod open_input;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| open_input::run(data));
