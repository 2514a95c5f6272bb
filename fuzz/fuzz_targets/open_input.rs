//! What the `open` fuzz target does with one input, kept free of libfuzzer so that the crate's
//! stable test suite (`crates/pnd-format/tests/fuzz_input.rs`) compiles and runs it too.
//!
//! Each input is opened as given, then again after its checksums are recomputed, since a fuzzer
//! cannot forge xxh3 and would otherwise never get past the table checksum. Any panic, abort or
//! out-of-bounds access is a bug; `Err` is the expected outcome for almost every input.

use pnd_format::{Mixture, OpenOptions};

fn read_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// Rewrites every in-bounds section checksum and then the header's table checksum.
pub fn fix_checksums(bytes: &mut [u8]) {
    let Some(count) = bytes.get(20..24).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]).min(16) as usize) else {
        return;
    };
    let table_end = (64 + 48 * count).min(bytes.len());
    for i in 0..count {
        let at = 64 + 48 * i;
        let (Some(off), Some(len)) = (read_u64(bytes, at + 8), read_u64(bytes, at + 16)) else { break };
        if let Some(end) = off.checked_add(len).filter(|&e| e <= bytes.len() as u64) {
            let sum = xxhash_rust::xxh3::xxh3_64(&bytes[off as usize..end as usize]);
            if let Some(dst) = bytes.get_mut(at + 32..at + 40) {
                dst.copy_from_slice(&sum.to_le_bytes());
            }
        }
    }
    let mut head = bytes[..table_end].to_vec();
    if let Some(field) = head.get_mut(32..40) {
        field.fill(0);
        let sum = xxhash_rust::xxh3::xxh3_64(&head);
        bytes[32..40].copy_from_slice(&sum.to_le_bytes());
    }
}

pub fn open(bytes: &[u8]) {
    for verify_checksums in [true, false] {
        if let Ok(m) = Mixture::from_bytes("fuzz.pnd", bytes, &OpenOptions { verify_checksums }) {
            let mut w = 0.0;
            for level in m.level_views() {
                w += level.elements.iter().map(|e| e.weight()).sum::<f64>() + level.nodes.len() as f64;
            }
            assert!(w.is_finite());
        }
    }
}

/// Opens `data` as given and with recomputed checksums.
pub fn run(data: &[u8]) {
    open(data);
    let mut fixed = data.to_vec();
    fix_checksums(&mut fixed);
    open(&fixed);
}
