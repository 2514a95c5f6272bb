//! How much memory this process can still allocate, so that work which cannot fit (a bake, a
//! render's image) is refused up front with its estimate instead of failing half-way or being
//! killed.
//!
//! The figure is the least of what is known (Linux): the system's available memory
//! (`MemAvailable` of `/proc/meminfo`), the room left under the process's cgroup limit
//! (`memory.max − memory.current`, cgroup v2) and the room left under its address-space limit
//! (`ulimit -v`: `RLIMIT_AS` of `/proc/self/limits` less `VmSize`). Where none is known (other
//! systems) nothing is refused for memory.

use std::path::Path;

/// Bytes this process can still allocate, or `None` when nothing is known.
pub fn available() -> Option<u64> {
    [system_available(), cgroup_available(), address_space_available()].into_iter().flatten().min()
}

/// A byte count for messages: `5.6 GB`, `730 MB`, `12 kB` (powers of 1000).
pub fn format_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else {
        format!("{:.0} kB", (b / 1e3).max(1.0))
    }
}

/// The value in kB of the line `key:  N kB` of a `/proc` status-like file.
fn proc_kb(text: &str, key: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(key) && l[key.len()..].starts_with(':'))?;
    let n: u64 = line[key.len() + 1..].split_whitespace().next()?.parse().ok()?;
    n.checked_mul(1024)
}

fn system_available() -> Option<u64> {
    proc_kb(&std::fs::read_to_string("/proc/meminfo").ok()?, "MemAvailable")
}

fn cgroup_available() -> Option<u64> {
    // cgroup v2: the line `0::/path` of /proc/self/cgroup.
    let own = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let rel = own.lines().find_map(|l| l.strip_prefix("0::"))?;
    let dir = Path::new("/sys/fs/cgroup").join(rel.trim_start_matches('/'));
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok();
    let max: u64 = read("memory.max")?.trim().parse().ok()?; // "max" (no limit) does not parse
    let current: u64 = read("memory.current")?.trim().parse().ok()?;
    Some(max.saturating_sub(current))
}

fn address_space_available() -> Option<u64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits.lines().find(|l| l.starts_with("Max address space"))?;
    let soft: u64 = line["Max address space".len()..].split_whitespace().next()?.parse().ok()?; // "unlimited" does not parse
    let used = proc_kb(&std::fs::read_to_string("/proc/self/status").ok()?, "VmSize").unwrap_or(0);
    Some(soft.saturating_sub(used))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_lines_and_byte_counts_read_and_print_as_expected() {
        let text = "MemTotal:       24000000 kB\nMemAvailable:   2000000 kB\n";
        assert_eq!(proc_kb(text, "MemAvailable"), Some(2_048_000_000));
        assert_eq!(proc_kb(text, "Mem"), None);
        assert_eq!(format_bytes(5_600_000_000), "5.6 GB");
        assert_eq!(format_bytes(730_000_000), "730 MB");
        assert_eq!(format_bytes(12), "1 kB");
        if Path::new("/proc/meminfo").exists() {
            assert!(available().is_some_and(|b| b > 0));
        }
    }
}
