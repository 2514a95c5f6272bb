//! `render farm`: an animation or a large frame as a Slurm job array (docs/farm.md).
//!
//! The submitting process bakes (or finds) the microstructure mixtures into the cache directory
//! once, as a render of the first frame would ([`crate::pipeline::PreparedScene::new`]), writes
//! two batch scripts into the work directory and submits them with `sbatch`: a job array with one
//! task per frame and tile (task `i` renders frame `A + i / N`, tile `i % N`, as a part, mapping
//! the baked files), and a merge job that runs after every task succeeded
//! (`--dependency=afterok`) and assembles the frames (`render merge`, which refuses a missing or
//! foreign part). `--resume` submits the tasks whose parts are missing or invalid again, and a
//! new merge job; `--dry-run` prints the scripts and the `sbatch` commands instead.
//!
//! Work directory (default `OUT.farm/` beside `OUT.png`): `render.sbatch`, `merge.sbatch`,
//! `parts.list` (every expected part, one per line, which the merge job reads with
//! `render merge --parts-from`: a command line naming 2^20 parts would pass Linux's limit on
//! the arguments of one command), `farm.json` (the identity of the image and the job ids),
//! `parts/` (`tileTTTT_FFFF.exr`) and `logs/`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use pnd_bake::cache::CacheOptions;
use pnd_format::atomic::{AtomicError, write_atomic};

use crate::film::numbered;
use crate::part::Part;
use crate::pipeline::PreparedScene;
use crate::scene::Scene;
use crate::settings::RenderSettings;
use crate::tiles::{SampleRange, Tile};

/// Version of `farm.json`.
pub const STATE_VERSION: u32 = 1;

/// A value refused for an `#SBATCH` line.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
#[error("expected a non-empty value on one line, got {0:?}")]
pub struct NotOneLine(pub String);

/// A value for an `#SBATCH` line: not empty, no line breaks.
fn one_line(s: &str) -> Result<String, NotOneLine> {
    if s.contains(['\n', '\r']) || s.trim().is_empty() { Err(NotOneLine(s.to_string())) } else { Ok(s.to_string()) }
}

/// The Slurm options of `render farm`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct SlurmArgs {
    /// Tiles per frame (row bands, `render --tile I/N`); every frame and tile is one array task.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub tiles: u32,
    /// Slurm partition of every job (sbatch --partition) [default: the cluster's default].
    #[arg(long, value_parser = one_line)]
    pub partition: Option<String>,
    /// CPUs of each task (sbatch --cpus-per-task); the task renders with that many threads.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub cpus_per_task: u32,
    /// Wall-clock limit of each job (sbatch --time, e.g. 30:00) [default: the partition's].
    #[arg(long, value_parser = one_line)]
    pub time: Option<String>,
    /// At most this many tasks of the array run at once (the array's `%M` throttle).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_parallel: Option<u32>,
    /// The cluster's MaxArraySize (array indices must be below it; Slurm's default is 1001).
    /// Larger jobs are submitted as several arrays, each task adding its array's base index.
    #[arg(long, default_value_t = 1001, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_array_size: u32,
    /// An extra sbatch option for every job, e.g. `--sbatch-arg=--account=lab` (repeatable).
    #[arg(long = "sbatch-arg", value_name = "OPTION", allow_hyphen_values = true, value_parser = one_line)]
    pub sbatch_args: Vec<String>,
    /// Directory of the batch scripts, parts, logs and state, on a filesystem every node sees
    /// [default: OUT's name with `.farm` beside OUT].
    #[arg(long)]
    pub work_dir: Option<PathBuf>,
    /// The render binary the jobs run, at a path every node sees [default: this binary].
    #[arg(long)]
    pub render_bin: Option<PathBuf>,
    /// Print the batch scripts and the sbatch commands instead of baking and submitting.
    #[arg(long)]
    pub dry_run: bool,
    /// Submit again only the tasks whose parts are missing or invalid (a failed, cancelled or
    /// timed-out task), and a new merge job; give the options of the first submission.
    #[arg(long)]
    pub resume: bool,
    /// Submit the render array held (start it with `scontrol release JOB`).
    #[arg(long)]
    pub hold: bool,
}

/// What to render: the image the farm splits, as `render` would render it in one process.
#[derive(Debug)]
pub struct FarmRequest<'a> {
    pub scene_path: PathBuf,
    pub scene: &'a Scene,
    pub settings: &'a RenderSettings,
    /// The image options every task is given (`RenderArgs::image_args`).
    pub image_args: Vec<String>,
    /// First and last frame (inclusive).
    pub frames: (u32, u32),
    /// Whether outputs carry frame numbers (`--frames` was given).
    pub numbered: bool,
    pub output: PathBuf,
    pub exr: Option<PathBuf>,
    pub exposure: f32,
    pub cache: CacheOptions,
    /// [`crate::part::PartInfo::identity`] of the image's parts.
    pub identity: String,
}

/// Why the farm could not be set up or submitted.
#[derive(Debug, thiserror::Error)]
pub enum FarmError {
    #[error("{}: {op}: {source}", path.display())]
    Io { path: PathBuf, op: &'static str, source: std::io::Error },
    #[error(transparent)]
    Write(#[from] AtomicError<std::io::Error>),
    #[error("{}: the path is not valid UTF-8 (batch scripts need text paths)", path.display())]
    NotUtf8 { path: PathBuf },
    #[error("cannot run {program}: {source} (is Slurm installed and on PATH?)")]
    Spawn { program: String, source: std::io::Error },
    #[error("{command} failed ({status}): {stderr}")]
    Slurm { command: String, status: String, stderr: String },
    #[error("{}: cannot read the farm state: {reason}", path.display())]
    State { path: PathBuf, reason: String },
    #[error(
        "{}: submitted with other scene contents or options (identity {found}, now {expected}); resume with the options of the first submission, or use another --work-dir",
        path.display()
    )]
    Changed { path: PathBuf, found: String, expected: String },
    #[error("job {job} of the farm in {} is still queued or running; wait for it or scancel {job} first", dir.display())]
    Running { job: String, dir: PathBuf },
    #[error("{tasks} tasks (frames × tiles) are more than a farm submits ({MAX_TASKS}); split the frame range")]
    TooManyTasks { tasks: u64 },
    #[error("{flag} {path:?}: the path holds a line break or another control character, which cannot go into a batch script")]
    ControlCharacter { flag: &'static str, path: PathBuf },
    #[error(transparent)]
    Micro(#[from] crate::microstructure::MicroError),
}

/// The most tasks one farm submits (each is an array index, a part file and a line of
/// `parts.list`).
pub const MAX_TASKS: u64 = 1 << 20;

/// The tasks (frames × tiles) of a farm of `frames` (first and last, inclusive) in `tiles`
/// tiles, refused beyond [`MAX_TASKS`]: checked before anything is done per frame.
pub fn check_task_count(frames: (u32, u32), tiles: u32) -> Result<u64, FarmError> {
    let tasks = (frames.1 as u64).saturating_sub(frames.0 as u64).saturating_add(1).saturating_mul(tiles as u64);
    if tasks > MAX_TASKS { Err(FarmError::TooManyTasks { tasks }) } else { Ok(tasks) }
}

/// Refuses a path with a control character (a line break, a tab, …) for `flag`: the output's
/// name becomes the job names and the work directory the `#SBATCH --output` lines, and a line
/// break there would end the line and start another (an `#SBATCH` option of its own).
pub fn check_script_path(flag: &'static str, path: &Path) -> Result<(), FarmError> {
    if path.to_string_lossy().chars().any(char::is_control) {
        return Err(FarmError::ControlCharacter { flag, path: path.to_path_buf() });
    }
    Ok(())
}

/// What `farm.json` records.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FarmState {
    pub version: u32,
    pub identity: String,
    pub frames: (u32, u32),
    pub tiles: u32,
    /// Array job ids of the last submission.
    pub render_jobs: Vec<String>,
    pub merge_job: Option<String>,
    /// Task indices of the last submission.
    pub submitted: Vec<u32>,
}

impl FarmState {
    /// Reads `farm.json`; `None` when there is none.
    pub fn read(path: &Path) -> Result<Option<FarmState>, FarmError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(FarmError::Io { path: path.to_path_buf(), op: "read", source: e }),
        };
        let state: FarmState =
            serde_json::from_str(&text).map_err(|e| FarmError::State { path: path.to_path_buf(), reason: e.to_string() })?;
        if state.version != STATE_VERSION {
            let reason = format!("version {}, this render reads {STATE_VERSION}", state.version);
            return Err(FarmError::State { path: path.to_path_buf(), reason });
        }
        Ok(Some(state))
    }

    fn write(&self, path: &Path) -> Result<(), FarmError> {
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        write_text(path, &text)
    }
}

fn write_text(path: &Path, text: &str) -> Result<(), FarmError> {
    write_atomic(path, &[], |f| f.write_all(text.as_bytes()))?;
    Ok(())
}

/// `s` quoted for the shell.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_=.,/:+%@".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn text(path: &Path) -> Result<&str, FarmError> {
    path.to_str().ok_or_else(|| FarmError::NotUtf8 { path: path.to_path_buf() })
}

fn absolute(path: &Path) -> Result<PathBuf, FarmError> {
    std::path::absolute(path).map_err(|e| FarmError::Io { path: path.to_path_buf(), op: "make absolute", source: e })
}

/// `0-3,5,7-9` for the sorted, distinct `ids` (Slurm's `--array` syntax).
pub fn array_spec(ids: &[u32]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < ids.len() {
        let mut j = i;
        while j + 1 < ids.len() && ids[j + 1] == ids[j] + 1 {
            j += 1;
        }
        out.push(if i == j { ids[i].to_string() } else { format!("{}-{}", ids[i], ids[j]) });
        i = j + 1;
    }
    out.join(",")
}

/// The file names of a farm in its work directory.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub work: PathBuf,
    pub parts: PathBuf,
    pub logs: PathBuf,
    pub render_script: PathBuf,
    pub merge_script: PathBuf,
    /// Every expected part, one per line: what the merge job merges.
    pub part_list: PathBuf,
    pub state: PathBuf,
}

impl Layout {
    pub fn new(work: &Path) -> Layout {
        Layout {
            work: work.to_path_buf(),
            parts: work.join("parts"),
            logs: work.join("logs"),
            render_script: work.join("render.sbatch"),
            merge_script: work.join("merge.sbatch"),
            part_list: work.join("parts.list"),
            state: work.join("farm.json"),
        }
    }

    /// The part of `tile` of `frame`: `parts/tileTTTT_FFFF.exr` (what `render --frames F -o
    /// parts/tileTTTT.exr` writes).
    pub fn part(&self, frame: u32, tile: u32) -> PathBuf {
        numbered(&self.parts.join(format!("tile{tile:04}.exr")), frame)
    }
}

/// One `sbatch` submission of (part of) the render array: indices relative to `base`.
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayJob {
    pub base: u32,
    pub spec: String,
}

/// A farm ready to write and submit.
#[derive(Debug)]
pub struct Farm {
    pub layout: Layout,
    pub frames: (u32, u32),
    pub tiles: u32,
    pub render_script: String,
    pub merge_script: String,
    /// The content of [`Layout::part_list`].
    pub part_list: String,
    slurm: SlurmArgs,
}

impl Farm {
    /// Builds the scripts of `req` split by `slurm` (paths made absolute, nothing written).
    pub fn new(req: &FarmRequest<'_>, slurm: &SlurmArgs) -> Result<Farm, FarmError> {
        check_task_count(req.frames, slurm.tiles)?;
        check_script_path("-o", &req.output)?;
        if let Some(w) = &slurm.work_dir {
            check_script_path("--work-dir", w)?;
        }
        let output = absolute(&req.output)?;
        let work = match &slurm.work_dir {
            Some(w) => absolute(w)?,
            None => {
                let stem = output.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "render".into());
                output.with_file_name(format!("{stem}.farm"))
            }
        };
        let layout = Layout::new(&work);
        let bin = match &slurm.render_bin {
            Some(b) => absolute(b)?,
            None => std::env::current_exe().map_err(|e| FarmError::Io {
                path: PathBuf::from("render"),
                op: "find this binary",
                source: e,
            })?,
        };
        let q = |p: &Path| text(p).map(shell_quote);
        let (bin, scene, cache) = (q(&bin)?, q(&absolute(&req.scene_path)?)?, q(&absolute(&req.cache.dir)?)?);
        let name = output.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let header = |job: &str, log: &str| -> Result<String, FarmError> {
            let mut h = format!("#!/bin/bash\n#SBATCH --job-name={}\n", shell_quote(&format!("{job}-{name}")));
            h += &format!("#SBATCH --output={}\n", q(&layout.logs.join(log))?);
            h += &format!("#SBATCH --cpus-per-task={}\n", slurm.cpus_per_task);
            if let Some(p) = &slurm.partition {
                h += &format!("#SBATCH --partition={p}\n");
            }
            if let Some(t) = &slurm.time {
                h += &format!("#SBATCH --time={t}\n");
            }
            for a in &slurm.sbatch_args {
                h += &format!("#SBATCH {a}\n");
            }
            Ok(h)
        };
        let (a, b) = req.frames;
        let n = slurm.tiles;
        let args: Vec<String> = req.image_args.iter().map(|a| shell_quote(a)).collect();
        let render_script = format!(
            "{}# Written by render farm (docs/farm.md). Task i renders frame {a} + i / {n}, tile i % {n}, as a part.\n\
             # Submit again one task i below the array size: sbatch --array=i {}\n\
             set -eu\n\
             i=$(( ${{PND_TASK_BASE:-0}} + SLURM_ARRAY_TASK_ID ))\n\
             frame=$(( {a} + i / {n} ))\n\
             tile=$(( i % {n} ))\n\
             exec {bin} {scene} {} --pnd-cache {cache} --footprint-frame {a} --frames \"$frame\" --tile \"$tile/{n}\" \\\n  \
             --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" -o {}\"/tile$(printf %04d \"$tile\").exr\"\n",
            header("pnd", "render-%A_%a.log")?,
            q(&layout.render_script)?,
            args.join(" "),
            q(&layout.parts)?,
        );
        let mut merge = format!(
            "{}# Written by render farm (docs/farm.md): assembles the parts once every render task succeeded.\n\
             set -eu\n\
             exec {bin} merge",
            header("pnd-merge", "merge-%j.log")?
        );
        if req.numbered {
            merge += &format!(" --frames {a}..{b}");
        }
        merge += &format!(" --expect-identity {} --exposure={} -o {}", req.identity, req.exposure, q(&output)?);
        if let Some(exr) = &req.exr {
            merge += &format!(" --exr {}", q(&absolute(exr)?)?);
        }
        // The parts by name (so a missing one is named), from a file: one command line naming
        // them all would pass the kernel's limit on a command's arguments (about 2 MB on Linux,
        // some 40 000 parts).
        merge += &format!(" \\\n  --parts-from {}\n", q(&layout.part_list)?);
        let mut part_list = String::new();
        for frame in a..=b {
            for t in 0..n {
                part_list += text(&layout.part(frame, t))?;
                part_list.push('\n');
            }
        }
        Ok(Farm { layout, frames: req.frames, tiles: n, render_script, merge_script: merge, part_list, slurm: slurm.clone() })
    }

    /// Number of array tasks (frames × tiles).
    pub fn task_count(&self) -> u32 {
        (self.frames.1 - self.frames.0 + 1) * self.tiles
    }

    /// Frame and tile of task `i`.
    pub fn task(&self, i: u32) -> (u32, u32) {
        (self.frames.0 + i / self.tiles, i % self.tiles)
    }

    /// The arrays that submit `tasks` (sorted, distinct), each below the array size limit.
    pub fn array_jobs(&self, tasks: &[u32]) -> Vec<ArrayJob> {
        let size = self.slurm.max_array_size.max(1);
        let mut out: Vec<ArrayJob> = Vec::new();
        let mut rest = tasks;
        while let Some(&first) = rest.first() {
            let base = first / size * size;
            let k = rest.iter().position(|&t| t >= base + size).unwrap_or(rest.len());
            let rel: Vec<u32> = rest[..k].iter().map(|t| t - base).collect();
            let mut spec = array_spec(&rel);
            if let Some(m) = self.slurm.max_parallel {
                spec += &format!("%{m}");
            }
            out.push(ArrayJob { base, spec });
            rest = &rest[k..];
        }
        out
    }

    /// The `sbatch` arguments submitting `job`.
    pub fn array_command(&self, job: &ArrayJob) -> Result<Vec<String>, FarmError> {
        let mut c = vec!["--parsable".to_string()];
        if self.slurm.hold {
            c.push("--hold".into());
        }
        c.push(format!("--array={}", job.spec));
        if job.base > 0 {
            c.push(format!("--export=ALL,PND_TASK_BASE={}", job.base));
        }
        c.push(text(&self.layout.render_script)?.to_string());
        Ok(c)
    }

    /// The `sbatch` arguments submitting the merge job after `after` (job ids).
    pub fn merge_command(&self, after: &[String]) -> Result<Vec<String>, FarmError> {
        let mut c = vec!["--parsable".to_string()];
        if !after.is_empty() {
            c.push(format!("--dependency=afterok:{}", after.join(":")));
            c.push("--kill-on-invalid-dep=yes".into());
        }
        c.push(text(&self.layout.merge_script)?.to_string());
        Ok(c)
    }

    /// Tasks whose part is missing, unreadable, or not the part of this image it should be.
    pub fn missing_tasks(&self, identity: &str, spp: u32) -> Vec<u32> {
        (0..self.task_count())
            .filter(|&i| {
                let (frame, tile) = self.task(i);
                !Part::read_info(&self.layout.part(frame, tile)).is_ok_and(|p| {
                    p.identity() == identity
                        && p.frame == frame
                        && p.tile == Tile { index: tile, count: self.tiles }
                        && p.samples == SampleRange::all(spp)
                })
            })
            .collect()
    }
}

/// Runs `program args`, returning its standard output.
fn slurm(program: &str, args: &[String]) -> Result<String, FarmError> {
    let out =
        Command::new(program).args(args).output().map_err(|source| FarmError::Spawn { program: program.to_string(), source })?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr).trim().replace('\n', "; ");
        return Err(FarmError::Slurm {
            command: format!("{program} {}", args.join(" ")),
            status: out.status.to_string(),
            stderr,
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Submits with `sbatch --parsable …` and returns the job id.
fn sbatch(args: &[String]) -> Result<String, FarmError> {
    let out = slurm("sbatch", args)?;
    let id = out.trim().split(';').next().unwrap_or_default().trim().to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(FarmError::Slurm {
            command: format!("sbatch {}", args.join(" ")),
            status: "no job id".into(),
            stderr: out.trim().to_string(),
        });
    }
    Ok(id)
}

/// The (array) job ids Slurm has queued or running.
fn queued_jobs() -> Result<Vec<String>, FarmError> {
    let out = slurm("squeue", &["--noheader".into(), "--format=%F".into()])?;
    Ok(out.lines().map(|l| l.trim().to_string()).filter(|l| !l.is_empty()).collect())
}

fn command_line(args: &[String]) -> String {
    std::iter::once("sbatch".to_string()).chain(args.iter().map(|a| shell_quote(a))).collect::<Vec<_>>().join(" ")
}

/// Sets up, bakes and submits the farm of `req` (module documentation); prints what it did.
pub fn run(req: &FarmRequest<'_>, slurm_args: &SlurmArgs, pool: &rayon::ThreadPool) -> Result<(), FarmError> {
    let farm = Farm::new(req, slurm_args)?;
    let layout = &farm.layout;
    let state = FarmState::read(&layout.state)?;
    if let Some(s) = &state
        && slurm_args.resume
        && s.identity != req.identity
    {
        return Err(FarmError::Changed { path: layout.state.clone(), found: s.identity.clone(), expected: req.identity.clone() });
    }
    let tasks: Vec<u32> =
        if slurm_args.resume { farm.missing_tasks(&req.identity, req.settings.spp) } else { (0..farm.task_count()).collect() };
    let (a, b) = farm.frames;
    let arrays = farm.array_jobs(&tasks);
    if slurm_args.dry_run {
        println!("# {} (render array)", layout.render_script.display());
        print!("{}", farm.render_script);
        println!("# {} (merge job)", layout.merge_script.display());
        print!("{}", farm.merge_script);
        println!(
            "# {} (written on submission: the {} parts the merge job reads, one per line)",
            layout.part_list.display(),
            farm.task_count()
        );
        println!("# submission ({} of {} tasks: frames {a}..{b} x {} tiles)", tasks.len(), farm.task_count(), farm.tiles);
        for (k, job) in arrays.iter().enumerate() {
            println!("JOB{k}=$({})", command_line(&farm.array_command(job)?));
        }
        let after: Vec<String> = (0..arrays.len()).map(|k| format!("JOB{k}")).collect();
        // `$JOBk` left unquoted so that the lines run as a shell script.
        let merge = command_line(&farm.merge_command(&after)?);
        let merge = after.iter().fold(merge, |m, j| m.replace(&format!(":{j}"), &format!(":${j}")));
        println!("{merge}");
        return Ok(());
    }
    // Nothing of this farm may still be running: its tasks would write the parts again.
    let queued = queued_jobs()?;
    let mut stale_merge = None;
    if let Some(s) = &state {
        if let Some(job) = s.render_jobs.iter().find(|j| queued.contains(j)) {
            return Err(FarmError::Running { job: job.clone(), dir: layout.work.clone() });
        }
        stale_merge = s.merge_job.clone().filter(|m| queued.contains(m));
        if let Some(m) = &stale_merge
            && !slurm_args.resume
        {
            return Err(FarmError::Running { job: m.clone(), dir: layout.work.clone() });
        }
    }
    if slurm_args.resume && tasks.is_empty() {
        if let Some(m) = &stale_merge {
            println!("farm: all {} parts are present; merge job {m} is queued", farm.task_count());
            return Ok(());
        }
        let outputs_exist = (a..=b).all(|f| {
            let name = if req.numbered { numbered(&req.output, f) } else { req.output.clone() };
            name.is_file()
        });
        if outputs_exist {
            println!("farm: all {} parts are present and the frames are merged; nothing to submit", farm.task_count());
            return Ok(());
        }
    }
    for dir in [&layout.work, &layout.parts, &layout.logs] {
        std::fs::create_dir_all(dir).map_err(|e| FarmError::Io { path: dir.clone(), op: "create directory", source: e })?;
    }
    // Bake once, here, for the footprints of the first frame, as one process would: the tasks
    // then only map the files (and wait on the cache's lock rather than bake twice if needed).
    let start = Instant::now();
    let cache = CacheOptions { dir: absolute(&req.cache.dir)?, ..req.cache.clone() };
    let prepared = pool.install(|| PreparedScene::new(req.scene, a, req.settings, &cache))?;
    for n in &prepared.notes {
        eprintln!("{n}");
    }
    if prepared.has_microstructure() {
        eprintln!("farm: microstructure ready in {:.2} s ({})", start.elapsed().as_secs_f64(), cache.dir.display());
    }
    drop(prepared);
    write_text(&layout.render_script, &farm.render_script)?;
    write_text(&layout.part_list, &farm.part_list)?;
    write_text(&layout.merge_script, &farm.merge_script)?;
    if let Some(m) = &stale_merge {
        // The old merge job waits for tasks that failed; this submission brings its own.
        let _ = slurm("scancel", std::slice::from_ref(m));
    }
    let mut render_jobs = Vec::new();
    for job in &arrays {
        render_jobs.push(sbatch(&farm.array_command(job)?)?);
    }
    let merge_job = sbatch(&farm.merge_command(&render_jobs)?)?;
    let new_state = FarmState {
        version: STATE_VERSION,
        identity: req.identity.clone(),
        frames: farm.frames,
        tiles: farm.tiles,
        render_jobs: render_jobs.clone(),
        merge_job: Some(merge_job.clone()),
        submitted: tasks.clone(),
    };
    new_state.write(&layout.state)?;
    let what = if slurm_args.resume { "resubmitted" } else { "submitted" };
    println!(
        "farm: {what} {} of {} tasks (frames {a}..{b} x {} tiles) as job {}; merge job {merge_job} runs after them",
        tasks.len(),
        farm.task_count(),
        farm.tiles,
        if render_jobs.is_empty() { "-".into() } else { render_jobs.join(", ") }
    );
    println!("farm: parts in {}, logs in {}", layout.parts.display(), layout.logs.display());
    if slurm_args.hold {
        println!("farm: the array is held; start it with: scontrol release {}", render_jobs.join(" "));
    }
    println!(
        "farm: a failed or cancelled task is submitted again by the same command with --resume, or alone: sbatch --array=I {}",
        layout.render_script.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_compress_runs_and_split_at_the_array_size() {
        assert_eq!(array_spec(&[0, 1, 2, 3, 5, 7, 8, 9]), "0-3,5,7-9");
        assert_eq!(array_spec(&[4]), "4");
        assert_eq!(array_spec(&[]), "");
        assert_eq!(shell_quote("/a/b-c.exr"), "/a/b-c.exr");
        assert_eq!(shell_quote("it's here"), "'it'\\''s here'");
        assert_eq!(shell_quote(""), "''");
    }
}
