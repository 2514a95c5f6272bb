//! The renderer's cache of baked mixtures (docs/glints.md, "Caching and level selection").
//!
//! For a normal map and the finest level a scene's footprints read, [`resolve`] returns a mapped
//! mixture that holds every level from there to the coarsest:
//! 1. `<stem>.pnd` beside the texture, when its `source.hash` is the texture's (a file placed
//!    there is used at whatever step and σr it was baked);
//! 2. else a file of the cache directory named [`cache_name`] whose finest level is fine enough
//!    and whose metadata matches the request: the hash, σr, step, wrap mode and green axis of the
//!    name and options, the bake rule's revision ([`BAKE_REVISION`]), and exactly the levels from
//!    its finest to the coarsest the map allows
//!    (a file renamed into the cache, or baked with other parameters, is not used: issue 13, W4);
//! 3. else a new bake of those levels, written atomically into the cache directory.
//!
//! Files that do not fit are reported ([`Skipped`]) and left alone. Temporary files that bakes
//! killed half-way (SIGKILL, a power cut) left in the cache directory are removed first, but only
//! those no live process writes ([`pnd_format::atomic::remove_stale_temporaries`]); the
//! directory is checked to be writable before a bake starts.
//!
//! Concurrent renders (the tasks of a Slurm job array sharing one cache directory) never bake
//! the same entry twice: before baking, [`resolve`] takes an exclusive `flock` on
//! `<cache name>.lock` in the cache directory (the kernel releases it when the holder exits,
//! also when it is killed), then looks for the entry again, so that a process that waited for
//! another one's bake maps its file. The lock file is removed by its holder when the entry is
//! written.

use std::path::{Path, PathBuf};
use std::time::Instant;

use pnd_format::{FormatError, GreenAxis, Metadata, Mixture, WrapMode, WriteOptions};

use crate::bake::{BAKE_REVISION, BakeParams, LevelSelection, NoProgress, bake, level_grids};
use crate::error::BakeError;
use crate::normal_map::NormalMap;

/// Level-0 element step (texels) of the renderer's own bakes (`render --pnd-step`). Measured by
/// `pnd-bench images` (docs/results.md §5): at step 1 one curved element per texel cannot follow a
/// groove's normals, and the P-NDF images of the grooved quads are 4–9% too dark; at step 0.5
/// their means are within 2% of the reference's, for 1.5–1.8× the render time at 16 spp.
pub const DEFAULT_STEP: f32 = 0.5;

/// Parameters of the bakes the cache does.
#[derive(Clone, Debug, PartialEq)]
pub struct CacheOptions {
    /// Where baked mixtures go (`render --pnd-cache`, default `.pnd-cache/` beside the scene).
    pub dir: PathBuf,
    /// Intrinsic roughness σr (projected-normal units).
    pub sigma_r: f32,
    /// Level-0 element step in texels.
    pub step: f32,
    /// Extra finer levels below the finest a request asks for, baked and required of cache files
    /// (a margin for footprints finer than the estimate).
    pub margin_levels: u32,
}

impl CacheOptions {
    /// The renderer's defaults for `scene`: the cache in `.pnd-cache/` beside it, σr of
    /// [`BakeParams::default`], step [`DEFAULT_STEP`], one level of margin.
    pub fn for_scene(scene: &Path) -> Self {
        let dir = scene.parent().map_or_else(|| PathBuf::from(".pnd-cache"), |d| d.join(".pnd-cache"));
        CacheOptions { dir, sigma_r: BakeParams::default().sigma_r, step: DEFAULT_STEP, margin_levels: 1 }
    }

    /// The bake parameters of a cache bake storing levels `min..` (wrap and green axis as the
    /// renderer loads maps: repeat, green up).
    fn params(&self, min: u32) -> BakeParams {
        BakeParams {
            step: self.step,
            sigma_r: self.sigma_r,
            levels: LevelSelection::Range { min, max: u32::MAX },
            ..BakeParams::default()
        }
    }
}

/// Where a resolved mixture came from.
#[derive(Clone, Debug, PartialEq)]
pub struct MixtureSource {
    pub path: PathBuf,
    /// Whether it was baked by this call (else it was found beside the texture or in the cache).
    pub baked: bool,
    /// Stored levels.
    pub levels: Vec<u32>,
    /// File size in bytes.
    pub bytes: u64,
    /// Seconds spent baking and writing (0 when reused).
    pub seconds: f64,
}

/// Why a candidate file does not serve a request.
#[derive(Debug, thiserror::Error)]
pub enum Mismatch {
    /// It does not open as a valid `.pnd` file.
    #[error(transparent)]
    Unreadable(#[from] FormatError),
    #[error("source hash {stored:016x} does not match the texture's {wanted:016x} (the texture changed since the bake)")]
    Hash { stored: u64, wanted: u64 },
    /// A bake parameter in its metadata is not the one its name and the cache stand for.
    #[error("baked with {name} {stored}, not the {wanted} of its name")]
    Param { name: &'static str, stored: String, wanted: String },
    /// It was baked by another bake rule than this baker's ([`BAKE_REVISION`]); `stored` is
    /// empty when the file records none (files baked before the revision was recorded).
    #[error("baked with bake_revision {}, not the {BAKE_REVISION} of this version of pnd (an older bake rule)", if stored.is_empty() { "(none recorded)" } else { stored })]
    Revision { stored: String },
    /// Its levels are not the contiguous run from its finest to the coarsest the map allows.
    #[error("holds levels {stored:?}, not levels {first} to {coarsest} with their grids")]
    Levels { stored: Vec<u32>, first: u32, coarsest: u32 },
}

/// A file [`resolve`] looked at and did not use.
#[derive(Debug)]
pub struct Skipped {
    pub path: PathBuf,
    pub why: Mismatch,
}

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: not used: {}", self.path.display(), self.why)
    }
}

/// The outcome of [`resolve`].
#[derive(Debug)]
pub struct Resolved {
    pub mixture: Mixture,
    pub source: MixtureSource,
    /// Files looked at and not used, in the order they were tried.
    pub skipped: Vec<Skipped>,
    /// Stale temporary files of killed bakes removed from the cache directory.
    pub removed: Vec<PathBuf>,
}

/// The cache file name for a texture's `stem`, its hash, the bake parameters and the finest
/// stored level: `<stem>-<hash>-r<σr>-h<step>-k<lobes>-e<tolerance>-L<k>.pnd`. Every cache file holds all levels from
/// its finest to the coarsest, so a file with a finer or equal finest level serves any request.
pub fn cache_name(stem: &str, hash: u64, opts: &CacheOptions, min_level: u32) -> String {
    format!("{}{min_level}.pnd", name_prefix(stem, hash, opts))
}

fn name_prefix(stem: &str, hash: u64, opts: &CacheOptions) -> String {
    let p = opts.params(0);
    format!("{stem}-{hash:016x}-r{}-h{}-k{}-e{}-L", opts.sigma_r, opts.step, p.max_lobes, p.lobe_tolerance)
}

/// The stored level indices of a mixture.
fn stored_levels(m: &Mixture) -> Vec<u32> {
    m.levels().iter().filter(|l| l.elements.count > 0).map(|l| l.level).collect()
}

/// Opens `path` and checks its source hash.
fn open_matching(path: &Path, hash: u64) -> Result<Mixture, Mismatch> {
    let m = Mixture::open(path)?;
    let stored = m.metadata().source.hash;
    if stored != hash {
        return Err(Mismatch::Hash { stored, wanted: hash });
    }
    Ok(m)
}

/// Checks that the metadata of a cache file holds what its name says: the bake parameters of
/// `opts` and levels `first..=coarsest` with the grids of a bake of `map`.
fn check_cache_file(meta: &Metadata, map: &NormalMap, opts: &CacheOptions, first: u32) -> Result<(), Mismatch> {
    let wanted = opts.params(first);
    let param = |name: &'static str, stored: String, want: String| {
        if stored == want { Ok(()) } else { Err(Mismatch::Param { name, stored, wanted: want }) }
    };
    param("sigma_r", meta.sigma_r.to_string(), wanted.sigma_r.to_string())?;
    param("step", meta.step.to_string(), wanted.step.to_string())?;
    param("wrap", meta.wrap.name().into(), WrapMode::Repeat.name().into())?;
    param("green", meta.green.name().into(), GreenAxis::Up.name().into())?;
    let builder = |name: &str| meta.builder.params.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone()).unwrap_or_default();
    param("max_lobes", builder("max_lobes"), wanted.max_lobes.to_string())?;
    param("lobe_tolerance", builder("lobe_tolerance"), wanted.lobe_tolerance.to_string())?;
    let revision = builder("bake_revision");
    if revision != BAKE_REVISION.to_string() {
        return Err(Mismatch::Revision { stored: revision });
    }
    param("size", format!("{}x{}", meta.source.width, meta.source.height), format!("{}x{}", map.width, map.height))?;
    let grids = level_grids(map.width, map.height, opts.step);
    let coarsest = grids.len() as u32 - 1;
    let stored: Vec<u32> = meta.levels.iter().filter(|l| l.elements.count > 0).map(|l| l.level).collect();
    let contiguous = stored.iter().copied().eq(first..=coarsest);
    let grids_match = meta.levels.iter().all(|l| grids.get(l.level as usize) == Some(&(l.grid[0], l.grid[1])));
    if !(contiguous && grids_match) {
        return Err(Mismatch::Levels { stored, first, coarsest });
    }
    Ok(())
}

/// The cache file for `stem` with finest level at most `min_level` that serves the request, the
/// coarsest first; files that do not fit are added to `skipped`.
fn find_in_cache(
    stem: &str,
    map: &NormalMap,
    hash: u64,
    min_level: u32,
    opts: &CacheOptions,
    skipped: &mut Vec<Skipped>,
) -> Option<(PathBuf, Mixture)> {
    let prefix = name_prefix(stem, hash, opts);
    let entries = std::fs::read_dir(&opts.dir).ok()?;
    let mut candidates: Vec<(u32, PathBuf)> = entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let k: u32 = name.strip_prefix(&prefix)?.strip_suffix(".pnd")?.parse().ok()?;
            (k <= min_level).then_some((k, e.path()))
        })
        .collect();
    // The coarsest suitable file is the smallest.
    candidates.sort_by_key(|c| std::cmp::Reverse(c.0));
    for (k, path) in candidates {
        match open_matching(&path, hash).and_then(|m| check_cache_file(m.metadata(), map, opts, k).map(|()| m)) {
            Ok(m) => return Some((path, m)),
            Err(why) => skipped.push(Skipped { path, why }),
        }
    }
    None
}

/// An exclusive advisory lock on a cache entry's lock file; the file is removed when the lock
/// is dropped (before it is released).
struct EntryLock {
    path: PathBuf,
    _file: std::fs::File,
}

impl Drop for EntryLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Locks `path` (created if missing), waiting for another holder. Holders remove the file when
/// they are done, so a lock taken on a file that was meanwhile removed (or replaced) is dropped
/// and taken again on the file now at `path`.
fn lock_entry(path: &Path) -> Result<EntryLock, BakeError> {
    let err = |source| BakeError::CacheLock { path: path.to_path_buf(), source };
    loop {
        let file = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(path).map_err(err)?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            rustix::fs::flock(&file, rustix::fs::FlockOperation::LockExclusive).map_err(|e| err(e.into()))?;
            let held = file.metadata().map_err(err)?;
            match std::fs::metadata(path) {
                Ok(now) if now.dev() == held.dev() && now.ino() == held.ino() => {}
                _ => continue,
            }
        }
        return Ok(EntryLock { path: path.to_path_buf(), _file: file });
    }
}

/// Finds or bakes the mixture of `texture` (`map`, whose file has xxh3-64 `hash`) holding every
/// level from `finest` (the finest level a request reads, less the options' margin) to the
/// coarsest; see the module documentation for the order of the search.
pub fn resolve(texture: &Path, map: &NormalMap, hash: u64, finest: u32, opts: &CacheOptions) -> Result<Resolved, BakeError> {
    let min_level = finest.saturating_sub(opts.margin_levels);
    let mut skipped = Vec::new();
    let removed = pnd_format::atomic::remove_stale_temporaries(&opts.dir);
    let found = |path: PathBuf, m: Mixture, skipped, removed| {
        let source = MixtureSource { path, baked: false, levels: stored_levels(&m), bytes: m.file_len(), seconds: 0.0 };
        Resolved { mixture: m, source, skipped, removed }
    };
    let stem = texture.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "texture".into());
    let beside = texture.with_extension("pnd");
    if beside.is_file() {
        match open_matching(&beside, hash) {
            Ok(m) => return Ok(found(beside, m, skipped, removed)),
            Err(why) => skipped.push(Skipped { path: beside, why }),
        }
    }
    if let Some(m) = find_in_cache(&stem, map, hash, min_level, opts, &mut skipped) {
        return Ok(found(m.0, m.1, skipped, removed));
    }
    std::fs::create_dir_all(&opts.dir).map_err(|source| BakeError::CacheDir { dir: opts.dir.clone(), source })?;
    let coarsest = level_grids(map.width, map.height, opts.step).len() as u32 - 1;
    let min = min_level.min(coarsest);
    let path = opts.dir.join(cache_name(&stem, hash, opts, min));
    // Refused before the bake: a cache directory nothing can be written into, or the texture.
    pnd_format::atomic::check_target(&path, &[texture])?;
    // One baker per entry: wait for the lock, then look again (another process may have baked
    // the file while this one waited). Files skipped in the first search are not reported twice.
    let _lock = lock_entry(&opts.dir.join(format!("{}.lock", cache_name(&stem, hash, opts, min))))?;
    let mut again = Vec::new();
    if let Some(m) = find_in_cache(&stem, map, hash, min_level, opts, &mut again) {
        return Ok(found(m.0, m.1, skipped, removed));
    }
    let start = Instant::now();
    let name = texture.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let baked = bake(map, &name, hash, &opts.params(min), &NoProgress).map_err(|e| match e {
        BakeError::Param { name, reason } => BakeError::ParamFor { path: texture.to_path_buf(), name, reason },
        other => other,
    })?;
    let bytes = pnd_format::write_mixture_protecting(
        &path,
        &[texture],
        &baked.metadata,
        &baked.elements,
        &baked.nodes,
        &WriteOptions::default(),
    )?;
    drop(baked);
    let mixture = Mixture::open(&path)?;
    let source =
        MixtureSource { path, baked: true, levels: stored_levels(&mixture), bytes, seconds: start.elapsed().as_secs_f64() };
    Ok(Resolved { mixture, source, skipped, removed })
}
