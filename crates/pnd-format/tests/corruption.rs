//! Hostile input: every truncation, every bit flip, and 10,000 random multi-field mutations must
//! give `Ok` or a typed error, never a panic; specific corruptions give errors naming the field.

mod common;

use pnd_format::header::SectionKind;
use pnd_format::*;
use proptest::prelude::*;

fn valid_file(zstd_level: Option<i32>) -> Vec<u8> {
    let m = common::random_mixture(5, &[37, 9, 2], 3);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.pnd");
    write_mixture(&p, &m.0, &m.1, &m.2, &WriteOptions { zstd_level }).unwrap();
    std::fs::read(p).unwrap()
}

fn put(bytes: &mut [u8], at: usize, value: &[u8]) {
    if let Some(dst) = bytes.get_mut(at..at + value.len()) {
        dst.copy_from_slice(value);
    }
}

/// Recomputes every in-bounds section checksum and then the table checksum, so a mutation reaches
/// the checks behind them.
fn fix_checksums(bytes: &mut [u8]) {
    if bytes.len() < 64 {
        return;
    }
    let count = u32::from_le_bytes(bytes[20..24].try_into().unwrap()).min(16) as usize;
    let table_end = (64 + 48 * count).min(bytes.len() / 48 * 48);
    for i in 0..count {
        let at = 64 + 48 * i;
        if at + 48 > table_end {
            break;
        }
        let off = u64::from_le_bytes(bytes[at + 8..at + 16].try_into().unwrap());
        let len = u64::from_le_bytes(bytes[at + 16..at + 24].try_into().unwrap());
        if let Some(end) = off.checked_add(len).filter(|&e| e <= bytes.len() as u64) {
            let sum = xxhash_rust::xxh3::xxh3_64(&bytes[off as usize..end as usize]);
            put(bytes, at + 32, &sum.to_le_bytes());
        }
    }
    let mut head = bytes[..table_end.max(64)].to_vec();
    head[32..40].fill(0);
    let sum = xxhash_rust::xxh3::xxh3_64(&head);
    put(bytes, 32, &sum.to_le_bytes());
}

/// Opens in memory with and without checksums and, on success, reads everything handed out.
fn open_all_ways(bytes: &[u8]) -> bool {
    let mut any_ok = false;
    for verify_checksums in [true, false] {
        if let Ok(m) = Mixture::from_bytes("mutant.pnd", bytes, &OpenOptions { verify_checksums }) {
            any_ok = true;
            let total: f64 =
                m.level_views().map(|l| l.elements.iter().map(|e| e.weight()).sum::<f64>() + l.nodes.len() as f64).sum();
            assert!(total.is_finite());
        }
    }
    any_ok
}

#[derive(Clone, Debug)]
enum Mutation {
    Truncate(usize),
    TruncateAtBoundary(usize, i8),
    FlipBit(usize),
    HeaderField(usize, u64),
    TableField(usize, usize, u64),
    SwapSections(usize, usize),
    ZeroLength(usize),
    Append(Vec<u8>),
    Overwrite(usize, Vec<u8>),
    FixChecksums,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let absurd =
        prop_oneof![Just(0u64), Just(1), Just(63), Just(64), Just(u32::MAX as u64), Just(u64::MAX), Just(1 << 40), any::<u64>()];
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), -2i8..3).prop_map(|(s, d)| Mutation::TruncateAtBoundary(s, d)),
        any::<usize>().prop_map(Mutation::FlipBit),
        (0usize..6, absurd.clone()).prop_map(|(f, v)| Mutation::HeaderField(f, v)),
        (0usize..3, 0usize..6, absurd).prop_map(|(e, f, v)| Mutation::TableField(e, f, v)),
        (0usize..3, 0usize..3).prop_map(|(a, b)| Mutation::SwapSections(a, b)),
        (0usize..3).prop_map(Mutation::ZeroLength),
        prop::collection::vec(any::<u8>(), 1..80).prop_map(Mutation::Append),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16)).prop_map(|(o, b)| Mutation::Overwrite(o, b)),
        Just(Mutation::FixChecksums),
    ]
}

fn boundaries(bytes: &[u8]) -> Vec<usize> {
    let mut b = vec![0, 64, 64 + 48 * 3];
    for e in common::entries(bytes) {
        b.push(e.offset as usize);
        b.push((e.offset + e.stored_len) as usize);
    }
    b
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let n = bytes.len().max(1);
    match m {
        Mutation::Truncate(at) => bytes.truncate(at % n),
        Mutation::TruncateAtBoundary(s, d) => {
            let b = [0usize, 64, 208, 256, 512, 1024, 2048, 2560, 4096];
            bytes.truncate((b[s % b.len()] as isize + *d as isize).max(0) as usize);
        }
        Mutation::FlipBit(bit) => {
            let bit = bit % (n * 8);
            if let Some(b) = bytes.get_mut(bit / 8) {
                *b ^= 1 << (bit % 8);
            }
        }
        Mutation::HeaderField(f, v) => {
            let (at, width) = [(8, 2), (10, 2), (12, 4), (16, 4), (20, 4), (24, 8)][*f];
            put(bytes, at, &v.to_le_bytes()[..width]);
        }
        Mutation::TableField(e, f, v) => {
            let (at, width) = [(0, 4), (4, 4), (8, 8), (16, 8), (24, 8), (32, 8)][*f];
            put(bytes, 64 + 48 * e + at, &v.to_le_bytes()[..width]);
        }
        Mutation::SwapSections(a, b) => {
            if bytes.len() >= 208 {
                let (ea, eb) = (64 + 48 * a, 64 + 48 * b);
                let ka: [u8; 4] = bytes[ea..ea + 4].try_into().unwrap();
                let kb: [u8; 4] = bytes[eb..eb + 4].try_into().unwrap();
                put(bytes, ea, &kb);
                put(bytes, eb, &ka);
            }
        }
        Mutation::ZeroLength(e) => {
            put(bytes, 64 + 48 * e + 16, &0u64.to_le_bytes());
            put(bytes, 64 + 48 * e + 24, &0u64.to_le_bytes());
        }
        Mutation::Append(tail) => bytes.extend_from_slice(tail),
        Mutation::Overwrite(at, data) => put(bytes, at % n, data),
        Mutation::FixChecksums => fix_checksums(bytes),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10_000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn ten_thousand_random_mutations_never_panic(
        zstd in any::<bool>(),
        mutations in prop::collection::vec(mutation(), 1..5),
        fix in any::<bool>(),
    ) {
        thread_local! {
            static FILES: [Vec<u8>; 2] = [valid_file(None), valid_file(Some(3))];
        }
        let mut bytes = FILES.with(|f| f[zstd as usize].clone());
        for m in &mutations {
            apply(&mut bytes, m);
        }
        if fix {
            fix_checksums(&mut bytes);
        }
        open_all_ways(&bytes);
    }
}

#[test]
fn every_truncation_is_rejected() {
    for zstd in [None, Some(3)] {
        let bytes = valid_file(zstd);
        for len in 0..bytes.len() {
            assert!(Mixture::from_bytes("t.pnd", &bytes[..len], &OpenOptions::default()).is_err(), "length {len}");
        }
        assert!(boundaries(&bytes).iter().all(|&b| b <= bytes.len()));
    }
}

#[test]
fn every_single_bit_flip_is_rejected_when_checksums_are_verified() {
    for zstd in [None, Some(3)] {
        let bytes = valid_file(zstd);
        assert!(open_all_ways(&bytes));
        for bit in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            assert!(Mixture::from_bytes("f.pnd", &b, &OpenOptions::default()).is_err(), "bit {bit} of {}", bytes.len());
            open_all_ways(&b);
        }
    }
}

#[test]
fn truncated_and_mutated_real_files_give_errors_through_open() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.pnd");
    let mut rng = common::Rng(99);
    for zstd in [None, Some(1)] {
        let bytes = valid_file(zstd);
        for cut in boundaries(&bytes).into_iter().filter(|&b| b < bytes.len()) {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            assert!(Mixture::open(&p).is_err(), "cut at {cut}");
        }
        for _ in 0..100 {
            let mut b = bytes.clone();
            let i = rng.below(b.len());
            b[i] ^= 1 << rng.below(8);
            std::fs::write(&p, &b).unwrap();
            assert!(Mixture::open(&p).is_err(), "flipped byte {i}");
        }
    }
}

#[test]
fn directories_empty_missing_and_foreign_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let err = Mixture::open(dir.path()).unwrap_err();
    assert!(matches!(err, FormatError::NotAFile { .. }), "{err}");
    let empty = dir.path().join("empty.pnd");
    std::fs::write(&empty, b"").unwrap();
    let err = Mixture::open(&empty).unwrap_err().to_string();
    assert!(err.contains("empty.pnd") && err.contains("header") && err.contains("0 bytes"), "{err}");
    let err = Mixture::open(dir.path().join("missing.pnd")).unwrap_err();
    assert!(matches!(err, FormatError::Io { op: "open", .. }), "{err}");
    let png = dir.path().join("image.png");
    let mut png_bytes = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    png_bytes.resize(300, 0);
    std::fs::write(&png, &png_bytes).unwrap();
    assert!(matches!(Mixture::open(&png).unwrap_err(), FormatError::BadMagic { .. }));
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "a text file that is long enough to hold a header, but is not one at all.\n").unwrap();
    assert!(matches!(Mixture::open(&text).unwrap_err(), FormatError::BadMagic { .. }));
}

#[test]
fn an_unknown_major_version_names_both_versions() {
    let mut bytes = valid_file(None);
    put(&mut bytes, 8, &7u16.to_le_bytes());
    put(&mut bytes, 10, &3u16.to_le_bytes());
    let err = Mixture::from_bytes("future.pnd", &bytes, &OpenOptions::default()).unwrap_err().to_string();
    assert!(err.contains("7.3") && err.contains("2.x") && err.contains("future.pnd"), "{err}");
}

#[test]
fn a_format_1_file_is_refused_with_a_re_bake_message() {
    // Format 1 held one moment-matched Gaussian per coarse cell and no measured errors.
    let mut bytes = valid_file(None);
    put(&mut bytes, 8, &1u16.to_le_bytes());
    put(&mut bytes, 10, &0u16.to_le_bytes());
    let err = Mixture::from_bytes("old.pnd", &bytes, &OpenOptions::default()).unwrap_err().to_string();
    assert!(err.contains("old.pnd") && err.contains("1.0") && err.contains("re-bake"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn a_newer_minor_version_with_an_unknown_section_kind_is_accepted() {
    let (meta, el, nodes) = common::random_mixture(5, &[10], 3);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.pnd");
    write_mixture(&p, &meta, &el, &nodes, &WriteOptions::default()).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    // Declared as version 2.1 the file still opens. Relabelling the nodes section with an unknown
    // kind then makes a 2.1 file skip it (so nodes are missing) and a 2.0 file reject the kind.
    put(&mut bytes, 10, &1u16.to_le_bytes());
    fix_checksums(&mut bytes);
    let m = Mixture::from_bytes("minor.pnd", &bytes, &OpenOptions::default()).unwrap();
    assert_eq!(m.version(), (2, 1));
    put(&mut bytes, 64 + 96, &99u32.to_le_bytes());
    fix_checksums(&mut bytes);
    let err = Mixture::from_bytes("minor.pnd", &bytes, &OpenOptions::default()).unwrap_err().to_string();
    assert!(err.contains("nodes section") && err.contains("missing"), "{err}");
    put(&mut bytes, 10, &0u16.to_le_bytes());
    fix_checksums(&mut bytes);
    let err = Mixture::from_bytes("minor.pnd", &bytes, &OpenOptions::default()).unwrap_err().to_string();
    assert!(err.contains("unknown section kind 99"), "{err}");
}

/// Applies `edit` to the decoded element and node arrays of an uncompressed file and fixes the
/// checksums, so only the structural validator can object.
fn with_arrays(edit: impl FnOnce(&mut [Element], &mut [Node])) -> Result<Mixture> {
    let mut bytes = valid_file(None);
    let e = common::section(&bytes, SectionKind::Elements);
    let n = common::section(&bytes, SectionKind::Nodes);
    let mut el: Vec<Element> =
        bytes[e.offset as usize..(e.offset + e.stored_len) as usize].chunks_exact(52).map(bytemuck::pod_read_unaligned).collect();
    let mut nodes: Vec<Node> =
        bytes[n.offset as usize..(n.offset + n.stored_len) as usize].chunks_exact(40).map(bytemuck::pod_read_unaligned).collect();
    edit(&mut el, &mut nodes);
    put(&mut bytes, e.offset as usize, bytemuck::cast_slice(&el));
    put(&mut bytes, n.offset as usize, bytemuck::cast_slice(&nodes));
    fix_checksums(&mut bytes);
    Mixture::from_bytes("edited.pnd", &bytes, &OpenOptions::default())
}

fn err_text(r: Result<Mixture>) -> String {
    r.map(|_| ()).unwrap_err().to_string()
}

#[test]
fn structural_corruptions_name_the_section_and_field() {
    assert!(with_arrays(|_, _| {}).is_ok());
    let t = err_text(with_arrays(|el, _| el[3].u_prec = [1.0, 2.0, 1.0]));
    assert!(t.contains("elements section") && t.contains("element 3") && t.contains("positive definite"), "{t}");
    let t = err_text(with_arrays(|el, _| el[0].jacobian[2] = f32::NAN));
    assert!(t.contains("element 0") && t.contains("finite"), "{t}");
    let t = err_text(with_arrays(|el, _| el[5].c = 0.0));
    assert!(t.contains("element 5"), "{t}");
    let t = err_text(with_arrays(|el, _| el[1].u[0] = 7.0));
    assert!(t.contains("element 1") && t.contains("outside its leaf"), "{t}");
    let t = err_text(with_arrays(|_, nodes| nodes[0].first = 0));
    assert!(t.contains("nodes section") && t.contains("node 0 first") && t.contains("after the node"), "{t}");
    let t = err_text(with_arrays(|_, nodes| nodes[0].u_max[1] = f32::INFINITY));
    assert!(t.contains("node 0 box") && t.contains("not finite"), "{t}");
    let t = err_text(with_arrays(|_, nodes| {
        let leaf = nodes.iter().position(|n| n.count > 1).unwrap();
        nodes[leaf].count -= 1;
    }));
    assert!(t.contains("leaf range") || t.contains("leaves"), "{t}");
    let t = err_text(with_arrays(|_, nodes| nodes[1].u_min[0] -= 1.0));
    assert!(t.contains("node 0 box") && t.contains("child 1"), "{t}");
}

/// Guards the mutation test's reach: with checksums recomputed, a good share of mutants must get
/// past the header and table into the metadata, BVH and element checks (or open successfully).
#[test]
fn checksum_fixed_mutations_reach_the_structural_checks() {
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strategy = prop::collection::vec(mutation(), 1..3);
    let base = valid_file(None);
    let (mut deep, mut ok, total) = (0, 0, 2000);
    for _ in 0..total {
        let mut bytes = base.clone();
        for m in strategy.new_tree(&mut runner).unwrap().current() {
            apply(&mut bytes, &m);
        }
        fix_checksums(&mut bytes);
        match Mixture::from_bytes("m.pnd", &bytes, &OpenOptions::default()) {
            Ok(_) => ok += 1,
            Err(FormatError::Invalid { section, field, .. })
                if ["metadata section", "elements section", "nodes section"].contains(&section.as_str())
                    && !["offset", "raw_len", "kind", "compression", "padding"].contains(&field.as_str()) =>
            {
                deep += 1
            }
            Err(_) => {}
        }
    }
    println!("{deep} of {total} mutants reached the structural checks, {ok} opened");
    assert!(deep + ok > total / 10, "{deep} deep, {ok} ok of {total}");
}

#[test]
fn h5_a_huge_sparse_file_is_refused_by_its_header_before_it_is_mapped() {
    // A 10 GB file of zeros (sparse: no disk) used to be mapped with MAP_POPULATE and read whole
    // (30–44 s, 10.5 GB) before "bad magic bytes"; the header is now read first. That the file is
    // not mapped is checked under an address-space limit by pnd-build's `h5_…` test.
    let dir = tempfile::tempdir().unwrap();
    let zeros = dir.path().join("zeros.pnd");
    std::fs::File::create(&zeros).unwrap().set_len(10 << 30).unwrap();
    assert!(matches!(Mixture::open(&zeros), Err(FormatError::BadMagic { .. })));
    // A real header followed by 10 GB: refused by the file length the header records.
    let (meta, el, nodes) = common::random_mixture(5, &[16], 4);
    let grown = dir.path().join("grown.pnd");
    write_mixture(&grown, &meta, &el, &nodes, &WriteOptions::default()).unwrap();
    std::fs::OpenOptions::new().write(true).open(&grown).unwrap().set_len(10 << 30).unwrap();
    let err = Mixture::open(&grown).unwrap_err();
    assert!(err.to_string().contains("header: file_len"), "{err}");
}
