//! The renderer's mixture cache: lookup beside the texture and in the cache directory, the checks
//! of a cache file's metadata against its name, and bakes written into the cache.

use std::path::{Path, PathBuf};

use pnd_bake::cache::{CacheOptions, Mismatch, cache_name, resolve};
use pnd_bake::generate::{Kind, generate, to_rgb16};
use pnd_bake::{BakeParams, LevelSelection, LoadOptions, NoProgress, NormalMap, WrapMode, bake};
use pnd_format::{WriteOptions, write_mixture};

/// A 32² bumps map written as `bumps_micro.png` in `dir`, loaded, with its hash.
fn texture(dir: &Path) -> (PathBuf, NormalMap, u64) {
    let path = dir.join("bumps_micro.png");
    pnd_bake::png::write_png(&path, &[], &to_rgb16(&generate(Kind::Bumps, 32, 4))).expect("write map");
    let (map, report) = NormalMap::load(&path, &LoadOptions::default()).expect("load");
    (path, map, report.hash)
}

fn options(dir: &Path) -> CacheOptions {
    CacheOptions { dir: dir.join("cache"), sigma_r: 0.005, step: 0.5, margin_levels: 0 }
}

#[test]
fn bakes_into_the_cache_once_then_reuses_the_file_and_prefers_one_beside_the_texture() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (tex, map, hash) = texture(dir.path());
    let opts = options(dir.path());
    let first = resolve(&tex, &map, hash, 2, &opts).expect("bake");
    assert!(first.source.baked && first.skipped.is_empty());
    assert_eq!(first.source.path, opts.dir.join(cache_name("bumps_micro", hash, &opts, 2)));
    assert_eq!(first.source.levels, (2..=6).collect::<Vec<_>>(), "levels 2 to the coarsest of a 64² grid");
    // A request for a coarser level is served by the same file; a finer one needs a new bake.
    let again = resolve(&tex, &map, hash, 3, &opts).expect("reuse");
    assert!(!again.source.baked && again.source.path == first.source.path);
    assert!(resolve(&tex, &map, hash, 1, &opts).expect("finer").source.baked);
    // A mixture beside the texture wins, whatever it was baked with.
    let beside = tex.with_extension("pnd");
    let b = bake(&map, "bumps_micro.png", hash, &BakeParams::default(), &NoProgress).expect("bake");
    write_mixture(&beside, &b.metadata, &b.elements, &b.nodes, &WriteOptions::default()).expect("write");
    let used = resolve(&tex, &map, hash, 0, &opts).expect("beside");
    assert_eq!((used.source.path, used.source.baked), (beside, false));
}

#[test]
fn w4_cache_files_whose_bake_parameters_differ_from_their_name_are_not_used() {
    // Issue 13, W4: a file baked with another step, σr, wrap or set of levels but saved under the
    // name the cache expects used to be taken on its source hash alone.
    let dir = tempfile::tempdir().expect("tempdir");
    let (tex, map, hash) = texture(dir.path());
    let opts = options(dir.path());
    std::fs::create_dir_all(&opts.dir).expect("mkdir");
    let planted = opts.dir.join(cache_name("bumps_micro", hash, &opts, 0));
    let right = BakeParams {
        step: 0.5,
        sigma_r: 0.005,
        levels: LevelSelection::Range { min: 0, max: u32::MAX },
        ..BakeParams::default()
    };
    let cases = [
        ("step", BakeParams { step: 1.0, ..right.clone() }),
        ("sigma_r", BakeParams { sigma_r: 0.01, ..right.clone() }),
        ("wrap", BakeParams { wrap: WrapMode::Clamp, ..right.clone() }),
        ("levels", BakeParams { levels: LevelSelection::Count(2), ..right.clone() }),
    ];
    for (what, params) in cases {
        let b = bake(&map.clone().with_wrap(params.wrap), "bumps_micro.png", hash, &params, &NoProgress).expect("bake");
        write_mixture(&planted, &b.metadata, &b.elements, &b.nodes, &WriteOptions::default()).expect("plant");
        let r = resolve(&tex, &map, hash, 0, &opts).expect("resolve");
        assert!(r.source.baked, "{what}: the planted file was used");
        assert_eq!(r.skipped.len(), 1, "{what}: {:?}", r.skipped);
        let ok = match (&r.skipped[0].why, what) {
            (Mismatch::Param { name, .. }, _) => *name == what,
            (Mismatch::Levels { .. }, "levels") => true,
            _ => false,
        };
        assert!(ok, "{what}: {}", r.skipped[0]);
        assert!(r.skipped[0].to_string().contains("not used"));
        // The new bake replaced the planted file with one that matches its name.
        let again = resolve(&tex, &map, hash, 0, &opts).expect("reuse");
        assert!(!again.source.baked && again.skipped.is_empty(), "{what}");
    }
}

/// A cache file of an older bake rule (its `bake_revision` older than this baker's, or absent as
/// in files baked before the revision was recorded) is reported and re-baked, not served: its
/// name and parameters alone match.
#[test]
fn cache_files_of_an_older_bake_rule_are_rebaked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (tex, map, hash) = texture(dir.path());
    let opts = options(dir.path());
    let fresh = resolve(&tex, &map, hash, 0, &opts).expect("bake");
    assert!(fresh.source.baked && fresh.skipped.is_empty());
    let path = fresh.source.path.clone();
    let current = pnd_bake::BAKE_REVISION.to_string();
    let older = (pnd_bake::BAKE_REVISION - 1).to_string();
    for stored in [Some(older.as_str()), None] {
        let m = pnd_format::Mixture::open(&path).expect("open");
        let mut meta = m.metadata().clone();
        let (elements, nodes) = (m.elements().to_vec(), m.nodes().to_vec());
        drop(m);
        let p = &mut meta.builder.params;
        let i = p.iter().position(|(n, _)| n == "bake_revision").expect("the bake records its revision");
        assert_eq!(p[i].1, current);
        match stored {
            Some(v) => p[i].1 = v.to_string(),
            None => {
                p.remove(i);
            }
        }
        write_mixture(&path, &meta, &elements, &nodes, &WriteOptions::default()).expect("plant");
        let r = resolve(&tex, &map, hash, 0, &opts).expect("resolve");
        assert!(r.source.baked, "{stored:?}: the older file was served");
        assert!(
            matches!(&r.skipped[..], [s] if matches!(&s.why, Mismatch::Revision { stored: got } if got.as_str() == stored.unwrap_or(""))),
            "{stored:?}: {:?}",
            r.skipped
        );
        let again = resolve(&tex, &map, hash, 0, &opts).expect("reuse");
        assert!(!again.source.baked && again.skipped.is_empty(), "{stored:?}: the re-bake is served");
    }
}

#[test]
fn a_changed_texture_does_not_match_the_cached_hash() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (tex, map, hash) = texture(dir.path());
    let opts = options(dir.path());
    resolve(&tex, &map, hash, 0, &opts).expect("bake");
    let r = resolve(&tex, &map, hash ^ 1, 0, &opts).expect("other hash");
    assert!(r.source.baked, "a file of another hash has another name");
    // A file beside the texture of another hash is reported and skipped.
    let beside = tex.with_extension("pnd");
    std::fs::copy(&r.source.path, &beside).expect("copy");
    let r = resolve(&tex, &map, hash, 0, &opts).expect("resolve");
    assert!(matches!(r.skipped[0].why, Mismatch::Hash { .. }), "{}", r.skipped[0]);
    assert!(!r.source.baked && r.source.path != beside);
}

#[test]
fn d6_temporaries_of_killed_bakes_are_removed_and_those_of_live_writers_kept() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (tex, map, hash) = texture(dir.path());
    let opts = options(dir.path());
    std::fs::create_dir_all(&opts.dir).expect("cache dir");
    // A bake killed by SIGKILL: its process is gone and nobody holds the file.
    let mut child = std::process::Command::new("true").spawn().expect("spawn");
    let dead = child.id();
    child.wait().expect("wait");
    let name = cache_name("bumps_micro", hash, &opts, 2);
    let left = opts.dir.join(format!("{name}.tmp-{dead}-Ab12Cd"));
    std::fs::write(&left, vec![0u8; 4096]).expect("write");
    // A bake still running in another process (pid 1 always runs).
    let live = opts.dir.join(format!("{name}.tmp-1-Ab12Cd"));
    std::fs::write(&live, b"partial").expect("write");
    let r = resolve(&tex, &map, hash, 2, &opts).expect("bake");
    assert_eq!(r.removed, vec![left.clone()]);
    assert!(!left.exists() && live.exists());
    assert!(r.source.baked);
}

#[test]
fn minor_an_unwritable_cache_directory_is_refused_before_the_bake() {
    // Nothing, not even root, creates files in /proc/self.
    if !Path::new("/proc/self").is_dir() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let (tex, map, hash) = texture(dir.path());
    let opts = CacheOptions { dir: PathBuf::from("/proc/self"), ..options(dir.path()) };
    let e = resolve(&tex, &map, hash, 0, &opts).map(|_| ()).expect_err("refused");
    assert!(e.to_string().contains("cannot write into directory /proc/self"), "{e}");
}

#[test]
fn concurrent_resolves_bake_an_entry_once() {
    // Four "tasks" of a job array asking for the same entry at once: one bakes under the entry's
    // lock, the others wait for it and map its file.
    let dir = tempfile::tempdir().expect("tempdir");
    let (tex, map, hash) = texture(dir.path());
    let opts = options(dir.path());
    let sources: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4).map(|_| s.spawn(|| resolve(&tex, &map, hash, 2, &opts).expect("resolve").source)).collect();
        handles.into_iter().map(|h| h.join().expect("thread")).collect()
    });
    assert_eq!(sources.iter().filter(|s| s.baked).count(), 1, "{sources:?}");
    assert!(sources.iter().all(|s| s.path == sources[0].path));
    let pnds =
        std::fs::read_dir(&opts.dir).unwrap().flatten().filter(|e| e.path().extension().is_some_and(|x| x == "pnd")).count();
    assert_eq!(pnds, 1);
}
