//! The writer's bytes match the annotated hex dump in docs/format.md, and the documented offsets.

mod common;

use pnd_format::header::{Header, SectionEntry};
use pnd_format::*;

fn tiny_file() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tiny.pnd");
    let (meta, el, nodes) = common::tiny();
    write_mixture(&p, &meta, &el, &nodes, &WriteOptions::default()).unwrap();
    std::fs::read(p).unwrap()
}

/// The bytes of the `xxd`-style lines (`OFFSET: hex groups  text`) in the doc's dump.
fn doc_dump() -> Vec<u8> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/format.md")).unwrap();
    let mut bytes = Vec::new();
    for line in doc.lines() {
        let Some((offset, rest)) = line.split_once(": ") else { continue };
        if offset.len() != 8 || !offset.bytes().all(|b| b.is_ascii_hexdigit()) {
            continue;
        }
        assert_eq!(usize::from_str_radix(offset, 16).unwrap(), bytes.len(), "dump line {offset}");
        let hex: String = rest[..rest.len().min(40)].chars().filter(|c| !c.is_whitespace()).collect();
        for i in (0..hex.len()).step_by(2) {
            bytes.push(u8::from_str_radix(&hex[i..i + 2], 16).unwrap());
        }
    }
    bytes
}

#[test]
fn the_tiny_file_matches_the_hex_dump_in_docs_format_md() {
    assert_eq!(tiny_file(), doc_dump());
}

#[test]
fn the_tiny_file_has_the_documented_header_table_and_section_offsets() {
    let bytes = tiny_file();
    assert_eq!(&bytes[0..8], b"\x89PND\r\n\x1a\n");
    assert_eq!(core::mem::size_of::<Header>(), 64);
    assert_eq!(core::mem::size_of::<SectionEntry>(), 48);
    assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), header::VERSION_MAJOR);
    assert_eq!(u32::from_le_bytes(bytes[16..20].try_into().unwrap()), 64 + 48 * 3);
    assert_eq!(u64::from_le_bytes(bytes[24..32].try_into().unwrap()), bytes.len() as u64);
    let mut head = bytes[..208].to_vec();
    head[32..40].fill(0);
    assert_eq!(u64::from_le_bytes(bytes[32..40].try_into().unwrap()), xxhash_rust::xxh3::xxh3_64(&head));
    let offsets: Vec<(u32, u64)> = common::entries(&bytes).iter().map(|e| (e.kind, e.offset)).collect();
    assert_eq!(offsets, [(1, 256), (2, 384), (3, 448)]);
    for e in common::entries(&bytes) {
        let stored = &bytes[e.offset as usize..(e.offset + e.stored_len) as usize];
        assert_eq!(e.checksum, xxhash_rust::xxh3::xxh3_64(stored));
    }
    let (meta, el, _) = common::tiny();
    assert_eq!(&bytes[256..327], &postcard::to_stdvec(&meta).unwrap()[..]);
    assert_eq!(&bytes[384..436], bytemuck::bytes_of(&el[0]));
    assert_eq!(f32::from_le_bytes(bytes[432..436].try_into().unwrap()), el[0].c);
    assert!((el[0].weight() - 1.0).abs() < 1e-6);
}
