//! Resolving `*BITMAP` paths to image files beside the scene.
//!
//! Rules, in order (the first existing file wins):
//! 1. `\` is read as `/` (3ds Max writes Windows paths).
//! 2. A relative path is taken relative to the ASE file's folder.
//! 3. The path's file name alone, beside the ASE file. This is the only candidate for absolute
//!    paths (`C:\...`, `/home/...`, idTech `//base/...`), which point at the artist's disk.
//! 4. Every path component matches case-insensitively when no exact match exists.
//! 5. If the file (with the extension written, if any) is not found, the same name with
//!    `png`, `tga`, `jpg`, `jpeg` and `bmp` is tried: engine paths often omit the extension
//!    (`models/.../console_base`) or name a format the asset pack converted.

use std::path::{Path, PathBuf};

const EXTENSIONS: &[&str] = &["png", "tga", "jpg", "jpeg", "bmp"];

/// Whether a `*BITMAP` value means "no bitmap" (`"None"` or empty).
pub fn is_no_bitmap(bitmap: &str) -> bool {
    let b = bitmap.trim();
    b.is_empty() || b.eq_ignore_ascii_case("none")
}

/// Resolves `bitmap` against the folder holding the scene; `None` if no file matches.
pub fn resolve(bitmap: &str, scene_dir: &Path) -> Option<PathBuf> {
    let normalized = bitmap.trim().replace('\\', "/");
    let absolute = normalized.starts_with('/') || normalized.as_bytes().get(1) == Some(&b':');
    let components: Vec<&str> = normalized.split('/').filter(|c| !c.is_empty()).collect();
    let (&name, dirs) = components.split_last()?;
    if !absolute && let Some(p) = resolve_components(scene_dir, dirs, name) {
        return Some(p);
    }
    resolve_components(scene_dir, &[], name)
}

fn resolve_components(base: &Path, dirs: &[&str], name: &str) -> Option<PathBuf> {
    let mut dir = base.to_path_buf();
    for &c in dirs {
        match c {
            "." => {}
            ".." => dir.push(".."),
            _ => dir = find_case_insensitive(&dir, c, true)?,
        }
    }
    if let Some(p) = find_case_insensitive(&dir, name, false) {
        return Some(p);
    }
    let stem = Path::new(name).file_stem()?.to_str()?;
    EXTENSIONS.iter().find_map(|ext| find_case_insensitive(&dir, &format!("{stem}.{ext}"), false))
}

fn find_case_insensitive(dir: &Path, name: &str, want_dir: bool) -> Option<PathBuf> {
    let ok = |p: &Path| if want_dir { p.is_dir() } else { p.is_file() };
    let exact = dir.join(name);
    if ok(&exact) {
        return Some(exact);
    }
    std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .find(|e| e.file_name().to_str().is_some_and(|n| n.eq_ignore_ascii_case(name)) && ok(&e.path()))
        .map(|e| e.path())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_engine_relative_and_extensionless_paths_resolve_beside_the_scene() {
        let dir = tempfile::tempdir().expect("temp dir");
        let root = dir.path();
        std::fs::create_dir_all(root.join("Maps/sub")).expect("mkdir");
        std::fs::write(root.join("Wood.PNG"), b"x").expect("write");
        std::fs::write(root.join("Maps/sub/stone.tga"), b"x").expect("write");
        std::fs::write(root.join("console_base.png"), b"x").expect("write");
        assert_eq!(resolve(r"C:\Users\artist\textures\wood.png", root), Some(root.join("Wood.PNG")));
        assert_eq!(resolve("maps\\SUB\\Stone.tga", root), Some(root.join("Maps/sub/stone.tga")));
        assert_eq!(resolve("models/mapobjects/vega/console/console_base", root), Some(root.join("console_base.png")));
        assert_eq!(resolve("//base/textures/missing", root), None);
        assert!(is_no_bitmap("None") && is_no_bitmap("  ") && !is_no_bitmap("a.png"));
    }
}
