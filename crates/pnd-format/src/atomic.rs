//! Atomic file replacement: the one way the pnd tools write a file (`.pnd` mixtures, normal maps,
//! level pictures, NDF images, rendered PNG and EXR frames).
//!
//! [`write_atomic`] streams the bytes into `NAME.tmp-PID-XXXXXX` beside the target (`PID` is the
//! writing process), fsyncs it, renames it over the target and fsyncs the directory, so that a
//! crash or an error leaves the old file or the new one, never half a file; on an error the
//! temporary file is removed. Before anything is written it refuses ([`TargetError`]) a target
//! whose directory is missing or cannot be written into, a target that is one of the command's
//! inputs (a bake of `same.png -o same.png` would replace the map it reads), and an existing
//! target that is not a regular file (a directory, a fifo, a device: a rename would replace the
//! device node itself). Permissions are those of a plain `File::create`: a new file gets `0o666`
//! minus the umask (`0o644` under umask 022), a replaced file keeps its mode.
//!
//! Faults: a process that calls [`remove_temporaries_on_signals`] removes its temporary files when
//! it is stopped by SIGTERM, SIGHUP or SIGINT (one it inherited as ignored, as under `nohup`, stays
//! ignored), and a file-size limit (SIGXFSZ) becomes a write error. A writer that dies without
//! cleaning up (SIGKILL, a power cut) leaves its temporary; [`remove_stale_temporaries`] removes
//! those of a directory, and only those no live process writes: each writer holds an exclusive
//! `flock` on its temporary while it writes, and a temporary is stale only when that lock is free
//! and its process `PID` no longer runs.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

use tempfile::NamedTempFile;

/// Why a path cannot be written atomically; found before any byte is written.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    #[error("{}: the path has no file name", path.display())]
    NoFileName { path: PathBuf },
    #[error("{}: cannot write: directory {} does not exist", path.display(), dir.display())]
    NoDirectory { path: PathBuf, dir: PathBuf },
    #[error("{}: refusing to write over {}, an input of this command", path.display(), input.display())]
    IsInput { path: PathBuf, input: PathBuf },
    #[error("{}: refusing to replace {kind} (only regular files are written)", path.display())]
    NotRegular { path: PathBuf, kind: &'static str },
    #[error("{}: cannot write into directory {}: {source}", path.display(), dir.display())]
    NotWritable { path: PathBuf, dir: PathBuf, source: io::Error },
}

/// Why an atomic write failed. `E` is the error of the caller's encoder.
#[derive(Debug, thiserror::Error)]
pub enum AtomicError<E: std::error::Error + 'static> {
    #[error(transparent)]
    Target(#[from] TargetError),
    #[error("{}: {op}: {source}", path.display())]
    Io { path: PathBuf, op: &'static str, source: io::Error },
    /// The encoder passed to [`write_atomic`] failed.
    #[error("{}: {source}", path.display())]
    Encode { path: PathBuf, source: E },
}

/// The directory a file at `path` goes into (`.` for a bare file name).
fn directory(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `path` made absolute through its directory's canonical form, for comparing paths of files that
/// may not exist yet; `path` itself when the directory does not resolve.
fn normalized(path: &Path) -> PathBuf {
    match (std::fs::canonicalize(directory(path)), path.file_name()) {
        (Ok(dir), Some(name)) => dir.join(name),
        _ => path.to_path_buf(),
    }
}

/// True when `a` and `b` name the same file: the same inode when both exist, else the same path
/// once their directories are resolved (two outputs that do not exist yet).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        #[cfg(unix)]
        (Ok(x), Ok(y)) => {
            use std::os::unix::fs::MetadataExt;
            x.dev() == y.dev() && x.ino() == y.ino()
        }
        (Ok(_), Err(_)) | (Err(_), Ok(_)) => false,
        _ => normalized(a) == normalized(b),
    }
}

/// What an existing non-regular file is, for the refusal message.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a fifo";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "a file that is not a regular file"
}

/// Checks that `path` may be written by [`write_atomic`]: it has a file name, its directory
/// exists and a file can be created in it (a temporary is created and removed again), it is none
/// of `inputs`, and if it exists it is a regular file. Returns the existing file's permissions, if
/// any. Commands call it before long work so a refusal comes first.
pub fn check_target(path: &Path, inputs: &[&Path]) -> Result<Option<std::fs::Permissions>, TargetError> {
    let existing = check_path(path, inputs)?;
    let dir = directory(path);
    drop(Temporary::create(&dir, path).map_err(|source| TargetError::NotWritable { path: path.to_path_buf(), dir, source })?);
    Ok(existing)
}

/// [`check_target`] without the probe of the directory.
fn check_path(path: &Path, inputs: &[&Path]) -> Result<Option<std::fs::Permissions>, TargetError> {
    if path.file_name().is_none() {
        return Err(TargetError::NoFileName { path: path.to_path_buf() });
    }
    let dir = directory(path);
    if !dir.is_dir() {
        return Err(TargetError::NoDirectory { path: path.to_path_buf(), dir });
    }
    if let Some(input) = inputs.iter().find(|i| same_file(path, i)) {
        return Err(TargetError::IsInput { path: path.to_path_buf(), input: input.to_path_buf() });
    }
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Ok(Some(m.permissions())),
        Ok(m) => Err(TargetError::NotRegular { path: path.to_path_buf(), kind: kind_of(&m) }),
        Err(_) => Ok(None),
    }
}

/// What separates a target's name from the rest of its temporary's name: `NAME.tmp-PID-XXXXXX`.
const TEMPORARY_MARK: &str = ".tmp-";

/// The temporary files this process is writing, for the signal handler.
static TEMPORARIES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn temporaries() -> MutexGuard<'static, Vec<PathBuf>> {
    TEMPORARIES.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A temporary file beside a target, locked and registered for removal on a signal while it
/// lives; dropping it removes the file, then forgets it (tempfile removes the file before it drops
/// the registration it holds with it).
struct Temporary {
    file: NamedTempFile<(File, Registration)>,
}

/// A path in [`TEMPORARIES`], taken out again on drop.
struct Registration(PathBuf);

impl Drop for Registration {
    fn drop(&mut self) {
        let mut list = temporaries();
        if let Some(i) = list.iter().position(|p| *p == self.0) {
            list.swap_remove(i);
        }
    }
}

impl Temporary {
    /// `NAME.tmp-PID-XXXXXX` in `dir` for the target `path`, created with `0o666` minus the umask
    /// (as `File::create` would; tempfile's default is `0o600`) and locked (`flock`, exclusive).
    /// The name is registered before the file exists, so a signal never finds a temporary it
    /// does not know.
    fn create(dir: &Path, path: &Path) -> io::Result<Temporary> {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let prefix = format!("{name}{TEMPORARY_MARK}{}-", std::process::id());
        let file = tempfile::Builder::new()
            .prefix(&prefix)
            .rand_bytes(6)
            .make_in(dir, |candidate| {
                let registration = Registration::new(candidate);
                let mut options = std::fs::OpenOptions::new();
                options.read(true).write(true).create_new(true);
                #[cfg(unix)]
                std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o666);
                let file = options.open(candidate)?;
                Ok((file, registration))
            })
            .map_err(without_path)?;
        // The lock tells `remove_stale_temporaries` in other processes that this file is being
        // written; on a file system without locks only the process id protects it.
        #[cfg(unix)]
        let _ = rustix::fs::flock(&file.as_file().0, rustix::fs::FlockOperation::NonBlockingLockExclusive);
        Ok(Temporary { file })
    }
}

impl Registration {
    /// Adds `path` to [`TEMPORARIES`] (until the registration is dropped).
    fn new(path: &Path) -> Registration {
        temporaries().push(path.to_path_buf());
        Registration(path.to_path_buf())
    }
}

/// tempfile's error without the random path it appends (`… at path "…"`): callers name the
/// target instead.
fn without_path(e: io::Error) -> io::Error {
    let text = e.to_string();
    match text.rfind(" at path ") {
        Some(i) => io::Error::new(e.kind(), text[..i].to_string()),
        None => e,
    }
}

/// Makes the process remove the temporary files of its unfinished atomic writes when it is asked
/// to stop (SIGTERM, SIGHUP, SIGINT) and then die of that signal, as it would have without the
/// handler; and turns SIGXFSZ (the file-size limit reached) into a write error, which removes the
/// temporary like any other error. The binaries call it once at start. The handler runs on a
/// thread of its own and keeps the registry locked until the process is gone, so no write
/// registers (and so creates) a temporary after the cleanup.
///
/// A stop signal the process inherited as ignored (`nohup` and `trap "" HUP` ignore SIGHUP, a
/// non-interactive shell's `cmd &` ignores SIGINT) gets no handler and stays ignored: the process
/// goes on through it, as it would have without this call.
#[cfg(unix)]
pub fn remove_temporaries_on_signals() -> io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGXFSZ};
    signal_hook::flag::register(SIGXFSZ, std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)))?;
    let mut stops = Vec::new();
    for signal in [SIGTERM, SIGHUP, SIGINT] {
        if !inherited_as_ignored(signal)? {
            stops.push(signal);
        }
    }
    if stops.is_empty() {
        return Ok(());
    }
    let mut signals = signal_hook::iterator::Signals::new(&stops)?;
    std::thread::Builder::new().name("pnd-signals".into()).spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let registered = temporaries();
            for path in registered.iter() {
                let _ = std::fs::remove_file(path);
            }
            let _ = signal_hook::low_level::emulate_default_handler(signal);
            std::process::exit(128 + signal);
        }
    })?;
    Ok(())
}

/// Whether `signal`'s disposition is "ignore" (`SIG_IGN`), as it is when the process inherited
/// it ignored and nothing has installed a handler since.
#[cfg(unix)]
fn inherited_as_ignored(signal: i32) -> io::Result<bool> {
    // SAFETY: `sigaction` is a plain C struct of integers, pointers and a signal set, for which
    // all zero bytes are a valid value.
    let mut current: libc::sigaction = unsafe { std::mem::zeroed() };
    // SAFETY: a null new action only queries the current disposition, written into `current`,
    // which is valid for writes; nothing is changed.
    if unsafe { libc::sigaction(signal, std::ptr::null(), &mut current) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(current.sa_sigaction == libc::SIG_IGN)
}

/// Without Unix signals there is nothing to install.
#[cfg(not(unix))]
pub fn remove_temporaries_on_signals() -> io::Result<()> {
    Ok(())
}

/// The writer's process id in a temporary's file name `NAME.tmp-PID-XXXXXX`.
fn temporary_pid(name: &str) -> Option<u32> {
    let rest = &name[name.rfind(TEMPORARY_MARK)? + TEMPORARY_MARK.len()..];
    let (pid, random) = rest.split_once('-')?;
    let digits = !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit());
    if !(digits && random.len() == 6 && random.bytes().all(|b| b.is_ascii_alphanumeric())) {
        return None;
    }
    pid.parse().ok()
}

/// The open, locked temporary `path` of process `pid` when no live process writes it: `pid` is not
/// this process and runs no more, and the file's lock is free (held while it is removed).
#[cfg(unix)]
fn stale(path: &Path, pid: u32) -> Option<File> {
    use rustix::process::{Pid, test_kill_process};
    if pid == std::process::id() {
        return None;
    }
    let pid = Pid::from_raw(i32::try_from(pid).ok()?)?;
    if test_kill_process(pid) != Err(rustix::io::Errno::SRCH) {
        return None;
    }
    let file = File::open(path).ok()?;
    rustix::fs::flock(&file, rustix::fs::FlockOperation::NonBlockingLockExclusive).ok()?;
    Some(file)
}

#[cfg(not(unix))]
fn stale(_: &Path, _: u32) -> Option<File> {
    None
}

/// Removes the temporary files that writers which died without cleaning up (SIGKILL, a power cut)
/// left in `dir`: regular files named `NAME.tmp-PID-XXXXXX` whose process no longer runs and that
/// no process holds locked. Files of live writers, and every other file, are left alone. Returns
/// the files removed.
pub fn remove_stale_temporaries(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = temporary_pid(&name) else { continue };
        if !entry.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        let path = entry.path();
        if let Some(lock) = stale(&path, pid) {
            if std::fs::remove_file(&path).is_ok() {
                removed.push(path);
            }
            drop(lock);
        }
    }
    removed.sort();
    removed
}

/// Writes a file atomically: checks the target ([`check_target`], `inputs` are the files the
/// command reads), lets `encode` write the whole content into a temporary file in the target's
/// directory (the file is positioned at 0; it may seek), fsyncs it, gives it the permissions a
/// plain create would, renames it over `path` and fsyncs the directory. On any error the
/// temporary file is removed and an existing file at `path` is left untouched.
pub fn write_atomic<T, E: std::error::Error + 'static>(
    path: &Path,
    inputs: &[&Path],
    encode: impl FnOnce(&mut File) -> Result<T, E>,
) -> Result<T, AtomicError<E>> {
    let existing = check_path(path, inputs)?;
    let dir = directory(path);
    let io_err = |op: &'static str| move |source: io::Error| AtomicError::Io { path: path.to_path_buf(), op, source };
    let mut temporary = Temporary::create(&dir, path).map_err(io_err("create temporary file"))?;
    let file = &mut temporary.file.as_file_mut().0;
    let value = encode(file).map_err(|source| AtomicError::Encode { path: path.to_path_buf(), source })?;
    if let Some(permissions) = existing {
        // Replacing a file keeps its mode, as writing into it would.
        file.set_permissions(permissions).map_err(io_err("set permissions"))?;
    }
    file.sync_all().map_err(io_err("fsync"))?;
    // Forgotten once renamed (the registration drops with the returned pair), or removed by
    // tempfile when the rename fails.
    let _renamed = temporary.file.persist(path).map_err(|e| AtomicError::Io {
        path: path.to_path_buf(),
        op: "rename temporary file",
        source: e.error,
    })?;
    // Persist the rename itself.
    if let Ok(d) = File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use std::io::Write;

    use super::*;

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect()
    }

    /// The process umask (Linux `/proc/self/status`), when it can be read.
    fn umask() -> Option<u32> {
        let s = std::fs::read_to_string("/proc/self/status").ok()?;
        let v = s.lines().find_map(|l| l.strip_prefix("Umask:"))?;
        u32::from_str_radix(v.trim(), 8).ok()
    }

    #[test]
    fn a_new_file_gets_the_mode_of_a_plain_create_and_a_replaced_file_keeps_its_mode() {
        use std::os::unix::fs::PermissionsExt;
        let Some(mask) = umask() else { return };
        let dir = tempfile::tempdir().unwrap();
        let (plain, atomic) = (dir.path().join("plain"), dir.path().join("atomic"));
        File::create(&plain).unwrap();
        write_atomic(&atomic, &[], |f| f.write_all(b"x")).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&atomic), mode(&plain));
        assert_eq!(mode(&atomic), 0o666 & !mask);
        std::fs::set_permissions(&atomic, std::fs::Permissions::from_mode(0o640)).unwrap();
        write_atomic(&atomic, &[], |f| f.write_all(b"y")).unwrap();
        assert_eq!(mode(&atomic), 0o640);
        assert_eq!(std::fs::read(&atomic).unwrap(), b"y");
    }

    #[test]
    fn a_failed_rename_removes_the_temporary_and_leaves_the_target_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("occupied");
        // The target turns into a non-empty directory while the content is written, after the
        // checks: the rename fails once every byte is written.
        let err = write_atomic(&target, &[], |f| {
            std::fs::create_dir(&target)?;
            std::fs::write(target.join("keep"), b"keep")?;
            f.write_all(b"content")
        })
        .unwrap_err();
        assert!(matches!(err, AtomicError::Io { op: "rename temporary file", .. }), "{err}");
        assert_eq!(std::fs::read(target.join("keep")).unwrap(), b"keep");
        assert!(leftovers(dir.path()).is_empty(), "{:?}", leftovers(dir.path()));
    }

    #[test]
    fn a_failing_encoder_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("x");
        let err = write_atomic(&target, &[], |_| Err::<(), _>(io::Error::other("encoder failed"))).unwrap_err();
        assert!(matches!(err, AtomicError::Encode { .. }) && err.to_string().contains("encoder failed"), "{err}");
        assert!(!target.exists() && leftovers(dir.path()).is_empty());
    }

    #[test]
    fn inputs_directories_fifos_and_missing_directories_are_refused_before_writing() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.png");
        std::fs::write(&input, b"input").unwrap();
        // The same file under another spelling.
        let again = dir.path().join(".").join("in.png");
        let err = write_atomic(&again, &[&input], |f| f.write_all(b"out")).unwrap_err();
        assert!(matches!(err, AtomicError::Target(TargetError::IsInput { .. })), "{err}");
        assert_eq!(std::fs::read(&input).unwrap(), b"input");
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        let err = write_atomic(&sub, &[], |f| f.write_all(b"out")).unwrap_err();
        assert!(matches!(err, AtomicError::Target(TargetError::NotRegular { kind: "a directory", .. })), "{err}");
        let fifo = dir.path().join("fifo");
        if std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
            let err = write_atomic(&fifo, &[], |f| f.write_all(b"out")).unwrap_err();
            assert!(matches!(err, AtomicError::Target(TargetError::NotRegular { kind: "a fifo", .. })), "{err}");
            assert!(std::os::unix::fs::FileTypeExt::is_fifo(&std::fs::metadata(&fifo).unwrap().file_type()));
        }
        let missing = dir.path().join("no/such/x");
        let err = write_atomic(&missing, &[], |f| f.write_all(b"out")).unwrap_err();
        assert!(err.to_string().contains("does not exist"), "{err}");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn d6_only_temporaries_of_dead_writers_are_stale() {
        let dir = tempfile::tempdir().unwrap();
        // A process that has exited (and been reaped): its id no longer runs.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let make = |name: String| {
            let p = dir.path().join(name);
            std::fs::write(&p, b"partial").unwrap();
            p
        };
        let left = make(format!("x.pnd.tmp-{dead}-a1B2c3"));
        let mine = make(format!("x.pnd.tmp-{}-a1B2c3", std::process::id()));
        let live = make("x.pnd.tmp-1-a1B2c3".to_string());
        let legacy = make("x.pnd.tmp-a1B2c3".to_string());
        let target = make("x.pnd".to_string());
        // A live writer of this process, locked as `write_atomic` locks it.
        let writing = Temporary::create(dir.path(), &target).unwrap();
        assert_eq!(temporary_pid(&writing.file.path().file_name().unwrap().to_string_lossy()), Some(std::process::id()));
        assert!(temporaries().iter().any(|p| p == writing.file.path()), "registered");
        assert_eq!(remove_stale_temporaries(dir.path()), vec![left.clone()]);
        for kept in [&mine, &live, &legacy, &target, &writing.file.path().to_path_buf()] {
            assert!(kept.exists(), "{} removed", kept.display());
        }
        // A temporary of a dead process that another process still holds locked (it inherited
        // the descriptor) is kept as well.
        let locked = make(format!("y.pnd.tmp-{dead}-zzzzzz"));
        let holder = File::open(&locked).unwrap();
        rustix::fs::flock(&holder, rustix::fs::FlockOperation::NonBlockingLockExclusive).unwrap();
        let other = File::open(&locked).unwrap();
        assert!(rustix::fs::flock(&other, rustix::fs::FlockOperation::NonBlockingLockExclusive).is_err());
        assert!(remove_stale_temporaries(dir.path()).is_empty() && locked.exists());
        drop(holder);
        // Another test thread may be spawning a process at this moment: between its fork and its
        // exec the child holds a copy of every descriptor, `holder`'s among them, and with it the
        // lock (a cold CI run once saw the file kept here). The copy closes at the exec
        // (close-on-exec), so the file must be removed within a few retries.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        let removed = loop {
            let removed = remove_stale_temporaries(dir.path());
            if !removed.is_empty() || std::time::Instant::now() > deadline {
                break removed;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        assert_eq!(removed, vec![locked]);
    }

    #[test]
    fn temporaries_are_registered_while_written_and_forgotten_after() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("t.bin");
        let seen =
            write_atomic(&target, &[], |_| Ok::<_, io::Error>(temporaries().iter().any(|p| p.starts_with(dir.path())))).unwrap();
        assert!(seen, "the temporary is registered while it is written");
        assert!(!temporaries().iter().any(|p| p.starts_with(dir.path())), "and forgotten once renamed");
        let _ = write_atomic(&target, &[], |_| Err::<(), _>(io::Error::other("fail")));
        assert!(!temporaries().iter().any(|p| p.starts_with(dir.path())), "and forgotten after an error");
    }

    #[test]
    fn minor_an_unwritable_directory_is_refused_by_check_target() {
        // Root may write into a 0o555 directory, but nobody creates files in /proc.
        let target = Path::new("/proc/self/x.pnd");
        if Path::new("/proc/self").is_dir() {
            let err = check_target(target, &[]).unwrap_err();
            assert!(matches!(err, TargetError::NotWritable { .. }), "{err}");
            assert!(err.to_string().contains("cannot write into directory /proc/self"), "{err}");
        }
    }

    #[test]
    fn same_file_compares_inodes_of_existing_files_and_resolved_paths_of_new_ones() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
        assert!(same_file(&a, &dir.path().join("./a.png")));
        assert!(!same_file(&a, &b));
        std::fs::write(&a, b"a").unwrap();
        assert!(same_file(&a, &dir.path().join("./a.png")));
        assert!(!same_file(&a, &b));
    }
}
