//! Write-then-open round trips on random mixtures, determinism, and the checksum option.

mod common;

use pnd_format::*;
use proptest::prelude::*;

fn write(
    dir: &std::path::Path,
    name: &str,
    m: &(Metadata, Vec<Element>, Vec<Node>),
    zstd_level: Option<i32>,
) -> std::path::PathBuf {
    let p = dir.join(name);
    write_mixture(&p, &m.0, &m.1, &m.2, &WriteOptions { zstd_level }).unwrap();
    p
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_mixtures_round_trip_identically_uncompressed_and_zstd(
        seed in any::<u64>(),
        sizes in prop::collection::vec(0usize..300, 0..4),
        leaf in 1usize..9,
        name in "[a-zA-Z0-9_.é-]{0,24}",
        params in prop::collection::vec(("[a-z]{1,8}", "[ -~]{0,12}"), 0..4),
        zstd in prop::option::of(-3i32..6),
        green_down in any::<bool>(),
        clamp in any::<bool>(),
    ) {
        let (mut meta, el, nodes) = common::random_mixture(seed, &sizes, leaf);
        meta.source.name = name;
        meta.builder.params = params;
        meta.green = if green_down { GreenAxis::Down } else { GreenAxis::Up };
        meta.wrap = if clamp { WrapMode::Clamp } else { WrapMode::Repeat };
        let dir = tempfile::tempdir().unwrap();
        let m = (meta, el, nodes);
        let p = write(dir.path(), "r.pnd", &m, zstd);
        let opened = Mixture::open(&p).unwrap();
        prop_assert_eq!(opened.metadata(), &m.0);
        prop_assert_eq!(opened.elements(), &m.1[..]);
        prop_assert_eq!(opened.nodes(), &m.2[..]);
        prop_assert_eq!(opened.is_compressed(), zstd.is_some());
        prop_assert_eq!(opened.is_mapped(), zstd.is_none());
        prop_assert_eq!(opened.file_len(), std::fs::metadata(&p).unwrap().len());
        for (view, info) in opened.level_views().zip(&m.0.levels) {
            let e = info.elements.first as usize..(info.elements.first + info.elements.count) as usize;
            prop_assert_eq!(view.elements, &m.1[e]);
            prop_assert_eq!(view.nodes.len() as u64, info.nodes.count);
        }
        let bytes = std::fs::read(&p).unwrap();
        let in_memory = Mixture::from_bytes("r.pnd", &bytes, &OpenOptions::default()).unwrap();
        prop_assert_eq!(in_memory.elements(), opened.elements());
        prop_assert_eq!(in_memory.nodes(), opened.nodes());
        prop_assert_eq!(in_memory.metadata(), opened.metadata());
    }
}

#[test]
fn identical_input_writes_byte_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    let m = common::random_mixture(7, &[500, 120, 30], 4);
    for zstd in [None, Some(3)] {
        let a = std::fs::read(write(dir.path(), "a.pnd", &m, zstd)).unwrap();
        let b = std::fs::read(write(dir.path(), "b.pnd", &m, zstd)).unwrap();
        assert_eq!(a, b, "zstd {zstd:?}");
    }
}

#[test]
fn compressed_files_are_smaller_for_redundant_data() {
    let dir = tempfile::tempdir().unwrap();
    let (meta, mut el, nodes) = common::random_mixture(3, &[2000], 8);
    for e in &mut el {
        e.jacobian = [0.0; 4];
        e.u_prec = [100.0, 0.0, 100.0];
    }
    let m = (meta, el, nodes);
    let raw = std::fs::metadata(write(dir.path(), "raw.pnd", &m, None)).unwrap().len();
    let packed = std::fs::metadata(write(dir.path(), "z.pnd", &m, Some(9))).unwrap().len();
    assert!(packed < raw, "{packed} >= {raw}");
}

#[test]
fn skipping_checksums_accepts_a_changed_but_valid_element_and_reports_it() {
    let m = common::random_mixture(11, &[40], 4);
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "c.pnd", &m, None);
    let mut bytes = std::fs::read(&p).unwrap();
    // Flip the lowest mantissa bit of element 0's c (the element stays valid).
    let elem_start = common::section(&bytes, pnd_format::header::SectionKind::Elements).offset as usize;
    bytes[elem_start + 48] ^= 1;
    let strict = Mixture::from_bytes("c.pnd", &bytes, &OpenOptions::default()).unwrap_err();
    assert!(matches!(&strict, FormatError::Checksum { section, .. } if section == "elements section"), "{strict}");
    let trusted = Mixture::from_bytes("c.pnd", &bytes, &OpenOptions { verify_checksums: false }).unwrap();
    assert!(!trusted.checksums_verified());
    assert_ne!(trusted.elements()[0].c, m.1[0].c);
    assert!(Mixture::open(&p).unwrap().checksums_verified());
}

/// The element and node slices of an uncompressed file point into the file's own mapping (read
/// from /proc/self/maps), so opening copies no array to the heap.
#[cfg(target_os = "linux")]
#[test]
fn uncompressed_arrays_are_used_in_place_from_the_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let m = common::random_mixture(8, &[3000, 700], 6);
    let p = write(dir.path(), "mapped.pnd", &m, None).canonicalize().unwrap();
    let opened = Mixture::open(&p).unwrap();
    let maps = std::fs::read_to_string("/proc/self/maps").unwrap();
    let ranges: Vec<(usize, usize)> = maps
        .lines()
        .filter(|l| l.ends_with(p.to_str().unwrap()))
        .map(|l| {
            let (a, b) = l.split_whitespace().next().unwrap().split_once('-').unwrap();
            (usize::from_str_radix(a, 16).unwrap(), usize::from_str_radix(b, 16).unwrap())
        })
        .collect();
    let inside = |ptr: usize, len: usize| ranges.iter().any(|&(a, b)| a <= ptr && ptr + len <= b);
    assert!(opened.is_mapped());
    assert!(inside(opened.elements().as_ptr() as usize, opened.elements().len() * 52), "{ranges:?}");
    assert!(inside(opened.nodes().as_ptr() as usize, opened.nodes().len() * 40), "{ranges:?}");
}
