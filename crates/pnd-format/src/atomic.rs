//! Atomic file replacement: the one way the pnd tools write a file (`.pnd` mixtures, normal maps,
//! level pictures, NDF images, rendered PNG and EXR frames).
//!
//! [`write_atomic`] streams the bytes into `NAME.tmp-XXXXXX` beside the target, fsyncs it, renames
//! it over the target and fsyncs the directory, so that a crash or an error leaves the old file or
//! the new one, never half a file; on an error the temporary file is removed. Before anything is
//! written it refuses ([`TargetError`]) a target whose directory is missing, a target that is one
//! of the command's inputs (a bake of `same.png -o same.png` would replace the map it reads), and
//! an existing target that is not a regular file (a directory, a fifo, a device: a rename would
//! replace the device node itself). Permissions are those of a plain `File::create`: a new file
//! gets `0o666` minus the umask (`0o644` under umask 022), a replaced file keeps its mode.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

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
/// exists, it is none of `inputs`, and if it exists it is a regular file. Returns the existing
/// file's permissions, if any. Commands call it before long work so a refusal comes first.
pub fn check_target(path: &Path, inputs: &[&Path]) -> Result<Option<std::fs::Permissions>, TargetError> {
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
    let existing = check_target(path, inputs)?;
    let dir = directory(path);
    let io_err = |op: &'static str| move |source: io::Error| AtomicError::Io { path: path.to_path_buf(), op, source };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let prefix = format!("{name}.tmp-");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).rand_bytes(6);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // Created with 0o666 minus the umask, as `File::create` would (tempfile's default is 0o600).
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(&dir).map_err(io_err("create temporary file"))?;
    let value = encode(tmp.as_file_mut()).map_err(|source| AtomicError::Encode { path: path.to_path_buf(), source })?;
    if let Some(permissions) = existing {
        // Replacing a file keeps its mode, as writing into it would.
        tmp.as_file().set_permissions(permissions).map_err(io_err("set permissions"))?;
    }
    tmp.as_file().sync_all().map_err(io_err("fsync"))?;
    tmp.persist(path).map_err(|e| AtomicError::Io { path: path.to_path_buf(), op: "rename temporary file", source: e.error })?;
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
