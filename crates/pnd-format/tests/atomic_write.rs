//! The writer replaces files atomically: on error no file and no temporary is left behind, and an
//! existing file stays intact.

mod common;

use pnd_format::*;

fn leftovers(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

#[test]
fn writing_into_a_missing_directory_errors_and_creates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (meta, el, nodes) = common::random_mixture(1, &[10], 4);
    let target = dir.path().join("no/such/dir/x.pnd");
    let err = write_mixture(&target, &meta, &el, &nodes, &WriteOptions::default()).unwrap_err();
    assert!(err.to_string().contains("does not exist"), "{err}");
    assert!(!target.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn refused_data_leaves_the_old_file_intact() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("x.pnd");
    let (meta, el, nodes) = common::random_mixture(2, &[20], 4);
    write_mixture(&target, &meta, &el, &nodes, &WriteOptions::default()).unwrap();
    let before = std::fs::read(&target).unwrap();
    let mut bad = el.clone();
    bad[4].s_prec = f32::NAN;
    let err = write_mixture(&target, &meta, &bad, &nodes, &WriteOptions::default()).unwrap_err();
    assert!(err.to_string().contains("element 4"), "{err}");
    assert_eq!(std::fs::read(&target).unwrap(), before);
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn a_directory_target_is_refused_before_writing_and_left_untouched() {
    // A rename over a non-empty directory would fail only after every byte is written; the writer
    // refuses non-regular targets first (issue 13, D5). The failure of the rename itself is
    // tested in `pnd_format::atomic`.
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("occupied.pnd");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("keep"), b"keep").unwrap();
    let (meta, el, nodes) = common::random_mixture(3, &[30], 4);
    for zstd_level in [None, Some(2)] {
        let err = write_mixture(&target, &meta, &el, &nodes, &WriteOptions { zstd_level }).unwrap_err();
        assert!(matches!(err, FormatError::Target(atomic::TargetError::NotRegular { .. })), "{err}");
        assert_eq!(std::fs::read(target.join("keep")).unwrap(), b"keep");
        assert!(leftovers(dir.path()).is_empty(), "{:?}", leftovers(dir.path()));
    }
}

#[test]
fn replacing_a_file_keeps_an_open_mapping_of_the_old_one_valid() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("x.pnd");
    let old = common::random_mixture(4, &[50], 4);
    let new = common::random_mixture(5, &[60], 4);
    write_mixture(&target, &old.0, &old.1, &old.2, &WriteOptions::default()).unwrap();
    let mapped = Mixture::open(&target).unwrap();
    write_mixture(&target, &new.0, &new.1, &new.2, &WriteOptions::default()).unwrap();
    assert_eq!(mapped.elements(), &old.1[..]);
    assert_eq!(Mixture::open(&target).unwrap().elements(), &new.1[..]);
    assert!(leftovers(dir.path()).is_empty());
}
