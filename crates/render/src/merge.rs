//! `render merge`: parts ([`crate::part`]) checked against each other and assembled into frames.
//!
//! [`plan`] reads only the parts' headers and refuses, naming the file, a part of another image
//! (scene contents, seed, size, settings or sample total differ from the first part's), of a
//! frame not asked for, or overlapping another part, and a frame some of whose pixels or samples
//! no part holds. [`MergePlan::assemble`] then adds, for every pixel, the exact sums of the parts
//! that hold it and divides by the frame's samples per pixel, exactly as a whole render does
//! ([`crate::sum`]): the film is bit-identical to the one-process image.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::film::Film;
use crate::part::{Part, PartError, PartInfo};
use crate::sum::RgbSum;

/// Why parts cannot be merged. Every variant names the part, or the frame and the rows and
/// samples that are missing.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("no parts given")]
    NoParts,
    #[error(transparent)]
    Part(#[from] PartError),
    #[error("{}: does not belong with {}: {what}", path.display(), reference.display())]
    Mismatch { path: PathBuf, reference: PathBuf, what: String },
    #[error("{}: is frame {frame}, outside --frames {first}..{last}", path.display())]
    FrameOutside { path: PathBuf, frame: u32, first: u32, last: u32 },
    #[error("{}: is frame {frame}, but {} is frame {reference_frame} (give --frames A..B to merge several frames)", path.display(), reference.display())]
    MixedFrames { path: PathBuf, frame: u32, reference: PathBuf, reference_frame: u32 },
    #[error("{}: overlaps {} ({})", path.display(), other.display(), what)]
    Overlap { path: PathBuf, other: PathBuf, what: String },
    #[error("frame {frame}: missing part: no part holds {what}")]
    Missing { frame: u32, what: String },
    #[error("{}: rendered with other scene contents or settings than expected (identity {found}, expected {expected})", path.display())]
    Identity { path: PathBuf, found: String, expected: String },
    #[error("{}: changed since its header was checked", path.display())]
    Changed { path: PathBuf },
    #[error("{}: cannot read the part list: {source}", path.display())]
    ListRead { path: PathBuf, source: std::io::Error },
    #[error("{}: larger than {MAX_PART_LIST_BYTES} bytes, the largest part list read", path.display())]
    ListTooLarge { path: PathBuf },
    #[error("{}:{line}: {reason}", path.display())]
    ListLine { path: PathBuf, line: u64, reason: &'static str },
}

/// Largest part list [`read_part_list`] reads (256 MiB: 2^20 paths of 256 bytes); larger files,
/// and streams that go on past it, are refused.
pub const MAX_PART_LIST_BYTES: u64 = 256 << 20;

/// Longest path of a part list, in bytes (Linux's `PATH_MAX`).
pub const MAX_PART_PATH_BYTES: usize = 4096;

/// The part files listed in the file at `path` (`render merge --parts-from`): one path per line,
/// as bytes (no quoting; `\n` ends a line), empty lines skipped, relative paths taken from the
/// current directory as on the command line. A NUL byte, a line longer than
/// [`MAX_PART_PATH_BYTES`] and a list longer than [`MAX_PART_LIST_BYTES`] are refused, naming
/// the list (and the line).
pub fn read_part_list(path: &Path) -> Result<Vec<PathBuf>, MergeError> {
    use std::io::{BufRead, Read};
    let io = |source| MergeError::ListRead { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_file() && meta.len() > MAX_PART_LIST_BYTES {
        return Err(MergeError::ListTooLarge { path: path.to_path_buf() });
    }
    let mut reader = std::io::BufReader::new(file.take(MAX_PART_LIST_BYTES + 1));
    let (mut parts, mut line, mut number, mut total) = (Vec::new(), Vec::new(), 0u64, 0u64);
    let refuse = |line, reason| MergeError::ListLine { path: path.to_path_buf(), line, reason };
    loop {
        line.clear();
        let n = (&mut reader).take(MAX_PART_PATH_BYTES as u64 + 1).read_until(b'\n', &mut line).map_err(io)?;
        if n == 0 {
            return Ok(parts);
        }
        number += 1;
        total += n as u64;
        if total > MAX_PART_LIST_BYTES {
            return Err(MergeError::ListTooLarge { path: path.to_path_buf() });
        }
        let text = line.strip_suffix(b"\n").unwrap_or(&line);
        if text.contains(&0) {
            return Err(refuse(number, "a NUL byte, which no path holds (is this a part list?)"));
        }
        if text.len() > MAX_PART_PATH_BYTES {
            return Err(refuse(number, "a line longer than 4096 bytes, the longest path (is this a part list?)"));
        }
        if text.is_empty() {
            continue;
        }
        #[cfg(unix)]
        let part = PathBuf::from(<std::ffi::OsStr as std::os::unix::ffi::OsStrExt>::from_bytes(text));
        #[cfg(not(unix))]
        let part = PathBuf::from(std::str::from_utf8(text).map_err(|_| refuse(number, "a path that is not UTF-8"))?);
        parts.push(part);
    }
}

/// What to merge.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MergeOptions {
    /// The frames to produce (every one must be complete); `None`: the parts are all of one frame.
    pub frames: Option<(u32, u32)>,
    /// The identity ([`PartInfo::identity`]) every part must have (`render farm` passes the one
    /// of the image it submitted).
    pub expect_identity: Option<String>,
}

/// Checked parts, by frame.
#[derive(Debug)]
pub struct MergePlan {
    frames: BTreeMap<u32, Vec<(PathBuf, PartInfo)>>,
    width: u32,
    height: u32,
    /// Samples per pixel of each frame.
    spp: BTreeMap<u32, u32>,
}

/// The first difference between two comma-separated setting lists, as `a` against `b`.
fn first_difference(a: &str, b: &str) -> String {
    let (xs, ys): (Vec<&str>, Vec<&str>) = (a.split(", ").collect(), b.split(", ").collect());
    match xs.iter().zip(&ys).find(|(x, y)| x != y) {
        Some((x, y)) => format!("{x}, not {y}"),
        None => format!("{a:?}, not {b:?}"),
    }
}

/// How `info` differs from the reference `r` in what every part of one image shares, if it does.
fn difference(info: &PartInfo, r: &PartInfo) -> Option<String> {
    if info.scene_hash != r.scene_hash {
        return Some(format!(
            "other scene contents ({} hashes to {}, {} to {})",
            info.scene, info.scene_hash, r.scene, r.scene_hash
        ));
    }
    if info.seed != r.seed {
        return Some(format!("seed {}, not {}", info.seed, r.seed));
    }
    if (info.width, info.height) != (r.width, r.height) {
        return Some(format!("size {}x{}, not {}x{}", info.width, info.height, r.width, r.height));
    }
    if info.settings != r.settings {
        return Some(format!("settings differ: {}", first_difference(&info.settings, &r.settings)));
    }
    if info.mixtures != r.mixtures {
        return Some(format!("other microstructure mixtures ({:?}, not {:?})", info.mixtures, r.mixtures));
    }
    if info.stratified != r.stratified {
        return Some("other --sampler".into());
    }
    if info.stratified && info.samples.total != r.samples.total {
        return Some(format!(
            "stratified for {} spp, not {} (render every pass of an image with the same --spp-total)",
            info.samples.total, r.samples.total
        ));
    }
    None
}

/// Reads the headers of `paths` and checks that they make up complete frames (module
/// documentation).
pub fn plan(paths: &[PathBuf], opts: &MergeOptions) -> Result<MergePlan, MergeError> {
    let Some(first) = paths.first() else { return Err(MergeError::NoParts) };
    let mut infos = Vec::with_capacity(paths.len());
    for p in paths {
        infos.push((p.clone(), Part::read_info(p)?));
    }
    let reference = infos[0].1.clone();
    let mut frames: BTreeMap<u32, Vec<(PathBuf, PartInfo)>> = BTreeMap::new();
    for (path, info) in infos {
        if let Some(what) = difference(&info, &reference) {
            return Err(MergeError::Mismatch { path, reference: first.clone(), what });
        }
        if let Some(expected) = &opts.expect_identity {
            let found = info.identity();
            if &found != expected {
                return Err(MergeError::Identity { path, found, expected: expected.clone() });
            }
        }
        match opts.frames {
            Some((a, b)) if !(a..=b).contains(&info.frame) => {
                return Err(MergeError::FrameOutside { path, frame: info.frame, first: a, last: b });
            }
            None if info.frame != reference.frame => {
                return Err(MergeError::MixedFrames {
                    path,
                    frame: info.frame,
                    reference: first.clone(),
                    reference_frame: reference.frame,
                });
            }
            _ => {}
        }
        frames.entry(info.frame).or_default().push((path, info));
    }
    if let Some((a, b)) = opts.frames
        && let Some(f) = (a..=b).find(|f| !frames.contains_key(f))
    {
        return Err(MergeError::Missing { frame: f, what: "any of its pixels".into() });
    }
    let mut spp = BTreeMap::new();
    for (&frame, parts) in &frames {
        spp.insert(frame, check_coverage(frame, reference.height, parts)?);
    }
    Ok(MergePlan { frames, width: reference.width, height: reference.height, spp })
}

/// Rows `a..b`, named as a tile when every part of the frame uses the same split and the rows
/// are one of its tiles.
fn rows_name(parts: &[(PathBuf, PartInfo)], a: u32, b: u32, height: u32) -> String {
    let counts: BTreeSet<u32> = parts.iter().map(|(_, i)| i.tile.count).collect();
    if let [n] = counts.iter().copied().collect::<Vec<_>>()[..]
        && n > 1
        && let Some(i) = (0..n).find(|&i| crate::tiles::Tile { index: i, count: n }.rows(height) == (a..b))
    {
        return format!("tile {i}/{n} (rows {a}..{b})");
    }
    format!("rows {a}..{b}")
}

/// Checks that every pixel row of the frame is held, for every sample index of the frame's
/// total, by exactly one part; returns the frame's samples per pixel.
fn check_coverage(frame: u32, height: u32, parts: &[(PathBuf, PartInfo)]) -> Result<u32, MergeError> {
    let stratified = parts[0].1.stratified;
    let total = if stratified { parts[0].1.samples.total } else { parts.iter().map(|(_, i)| i.samples.end()).max().unwrap_or(0) };
    let mut cuts: BTreeSet<u32> = [0, height].into();
    for (_, i) in parts {
        cuts.extend(i.rows);
    }
    let cuts: Vec<u32> = cuts.into_iter().collect();
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mut covering: Vec<&(PathBuf, PartInfo)> = parts.iter().filter(|(_, i)| i.rows[0] <= a && i.rows[1] >= b).collect();
        covering.sort_by_key(|(_, i)| (i.samples.first, i.samples.end()));
        let mut next = 0u32;
        let mut previous: Option<&(PathBuf, PartInfo)> = None;
        for part in covering {
            let s = part.1.samples;
            if s.first < next
                && let Some(prev) = previous
            {
                return Err(MergeError::Overlap {
                    path: part.0.clone(),
                    other: prev.0.clone(),
                    what: format!("frame {frame}, rows {a}..{b}, samples {}..{}", s.first, next.min(s.end())),
                });
            }
            if s.first > next {
                let rows = rows_name(parts, a, b, height);
                return Err(MergeError::Missing { frame, what: format!("{rows}, samples {next}..{}", s.first) });
            }
            next = s.end();
            previous = Some(part);
        }
        if next < total {
            let rows = rows_name(parts, a, b, height);
            return Err(MergeError::Missing { frame, what: format!("{rows}, samples {next}..{total}") });
        }
    }
    Ok(total)
}

impl MergePlan {
    /// The frames the plan produces, in order.
    pub fn frames(&self) -> impl Iterator<Item = u32> + '_ {
        self.frames.keys().copied()
    }

    /// Samples per pixel of `frame`.
    pub fn spp(&self, frame: u32) -> u32 {
        self.spp.get(&frame).copied().unwrap_or(0)
    }

    /// The part files of `frame`.
    pub fn parts(&self, frame: u32) -> impl Iterator<Item = &Path> {
        self.frames.get(&frame).into_iter().flatten().map(|(p, _)| p.as_path())
    }

    /// Reads the parts of `frame` and adds them into its image.
    pub fn assemble(&self, frame: u32) -> Result<Film, MergeError> {
        let (w, h) = (self.width, self.height);
        let mut film = Film::new(w, h);
        let Some(entries) = self.frames.get(&frame) else { return Ok(film) };
        let mut parts = Vec::with_capacity(entries.len());
        for (path, info) in entries {
            let part = Part::read(path)?;
            if &part.info != info {
                return Err(MergeError::Changed { path: path.clone() });
            }
            parts.push(part);
        }
        let spp = self.spp(frame);
        for y in 0..h {
            let holding: Vec<&Part> = parts.iter().filter(|p| (p.info.rows[0]..p.info.rows[1]).contains(&y)).collect();
            for x in 0..w {
                let mut sum = RgbSum::default();
                for p in &holding {
                    sum.add_sum(&p.sum(((y - p.info.rows[0]) * w + x) as usize));
                }
                film.pixels[(y * w + x) as usize] = sum.mean(spp);
            }
        }
        Ok(film)
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::part::PART_VERSION;
    use crate::sum::DIGITS;
    use crate::tiles::{SampleRange, Tile};

    const W: u32 = 3;
    const H: u32 = 5;

    /// The radiance of sample `i` of pixel `p` of frame `f` in these tests.
    fn sample(f: u32, p: u32, i: u32) -> Vec3 {
        Vec3::new(0.1 * (p + 1) as f32 + i as f32 * 1e-7, 1.0 / (i + 1) as f32, f as f32 + 1e-30)
    }

    fn write_part(dir: &Path, frame: u32, tile: Tile, samples: SampleRange, edit: impl Fn(&mut PartInfo)) -> PathBuf {
        let rows = tile.rows(H);
        let mut info = PartInfo {
            version: PART_VERSION,
            scene: "s.ase".into(),
            scene_hash: "00000000000000aa".into(),
            settings: "max_depth: 8, seed: 0".into(),
            seed: 0,
            width: W,
            height: H,
            frame,
            tile,
            rows: [rows.start, rows.end],
            samples,
            stratified: true,
            mixtures: Vec::new(),
        };
        edit(&mut info);
        let sums: Vec<[[u32; DIGITS]; 3]> = rows
            .flat_map(|y| (0..W).map(move |x| y * W + x))
            .map(|p| {
                let mut s = RgbSum::default();
                for i in samples.indices() {
                    s.add(sample(frame, p, i));
                }
                s.to_digits()
            })
            .collect();
        static COUNT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path = dir.join(format!("f{frame}_t{}of{}_s{}_{}_{n}.exr", tile.index, tile.count, samples.first, samples.end()));
        Part::new(info, &sums).unwrap().write(&path, &[]).unwrap();
        path
    }

    fn whole(frame: u32, spp: u32) -> Vec<Vec3> {
        (0..W * H)
            .map(|p| {
                let mut s = RgbSum::default();
                (0..spp).for_each(|i| s.add(sample(frame, p, i)));
                s.mean(spp)
            })
            .collect()
    }

    fn bits(v: &[Vec3]) -> Vec<u32> {
        v.iter().flat_map(|p| p.to_array().map(f32::to_bits)).collect()
    }

    #[test]
    fn tiles_and_sample_passes_merge_into_the_whole_image_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut paths = Vec::new();
        // Frame 0: three tiles, the middle one in two passes; frame 1 whole.
        for i in [0, 2] {
            paths.push(write_part(d, 0, Tile { index: i, count: 3 }, SampleRange::all(6), |_| {}));
        }
        paths.push(write_part(d, 0, Tile { index: 1, count: 3 }, SampleRange { first: 0, count: 2, total: 6 }, |_| {}));
        paths.push(write_part(d, 0, Tile { index: 1, count: 3 }, SampleRange { first: 2, count: 4, total: 6 }, |_| {}));
        paths.push(write_part(d, 1, Tile::WHOLE, SampleRange::all(6), |_| {}));
        let plan = plan(&paths, &MergeOptions { frames: Some((0, 1)), ..Default::default() }).unwrap();
        assert_eq!(plan.frames().collect::<Vec<_>>(), [0, 1]);
        for f in [0, 1] {
            assert_eq!(bits(&plan.assemble(f).unwrap().pixels), bits(&whole(f, 6)), "frame {f}");
        }
        let single = super::plan(&paths[4..], &MergeOptions::default()).unwrap();
        assert_eq!(single.spp(1), 6);
    }

    fn refusal(paths: &[PathBuf], opts: &MergeOptions) -> String {
        let e = plan(paths, opts).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        e
    }

    #[test]
    fn missing_overlapping_and_mismatched_parts_are_refused_naming_them() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let t = |i| Tile { index: i, count: 2 };
        let a = write_part(d, 0, t(0), SampleRange::all(4), |_| {});
        let b = write_part(d, 0, t(1), SampleRange::all(4), |_| {});
        let e = refusal(std::slice::from_ref(&a), &MergeOptions::default());
        assert!(e.contains("frame 0: missing part") && e.contains("tile 1/2 (rows 2..5)"), "{e}");
        let e = refusal(&[a.clone(), b.clone(), a.clone()], &MergeOptions::default());
        assert!(e.contains("overlaps") && e.contains(&a.display().to_string()), "{e}");
        let opts = MergeOptions { frames: Some((0, 1)), ..Default::default() };
        let e = refusal(&[a.clone(), b.clone()], &opts);
        assert!(e.contains("frame 1: missing part"), "{e}");
        let half = write_part(d, 0, t(1), SampleRange { first: 0, count: 2, total: 4 }, |_| {});
        let e = refusal(&[a.clone(), half.clone()], &MergeOptions::default());
        assert!(e.contains("tile 1/2 (rows 2..5), samples 2..4"), "{e}");
        type Edit = Box<dyn Fn(&mut PartInfo)>;
        let cases: [(&str, Edit); 5] = [
            ("other scene contents", Box::new(|i| i.scene_hash = "00000000000000bb".into())),
            ("seed 9, not 0", Box::new(|i| i.seed = 9)),
            (
                "size 3x6, not 3x5",
                Box::new(|i| {
                    i.height = 6;
                    i.rows = [3, 6];
                }),
            ),
            ("settings differ: max_depth: 4, not max_depth: 8", Box::new(|i| i.settings = "max_depth: 4, seed: 0".into())),
            ("stratified for 8 spp, not 4", Box::new(|i| i.samples.total = 8)),
        ];
        for (what, edit) in cases {
            let odd = write_part(d, 0, t(1), SampleRange::all(4), &*edit);
            let e = refusal(&[a.clone(), odd.clone()], &MergeOptions::default());
            assert!(e.contains(&odd.display().to_string()) && e.contains(what), "{what}: {e}");
        }
        let other_frame = write_part(d, 3, t(1), SampleRange::all(4), |_| {});
        let e = refusal(&[a.clone(), other_frame.clone()], &MergeOptions::default());
        assert!(e.contains("is frame 3, but") && e.contains(&other_frame.display().to_string()), "{e}");
        let e = refusal(&[a.clone(), other_frame], &MergeOptions { frames: Some((0, 1)), ..Default::default() });
        assert!(e.contains("outside --frames 0..1"), "{e}");
        let expect = MergeOptions { expect_identity: Some("0000000000000000".into()), ..Default::default() };
        let e = refusal(&[a.clone(), b.clone()], &expect);
        assert!(e.contains("identity"), "{e}");
        let ok = MergeOptions { expect_identity: Some(Part::read_info(&a).unwrap().identity()), ..Default::default() };
        plan(&[a, b], &ok).unwrap();
        let e = refusal(&[d.join("nope.exr")], &MergeOptions::default());
        assert!(e.contains("nope.exr"), "{e}");
    }
}
