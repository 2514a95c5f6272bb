//! Writes the one-element file annotated in `docs/format.md` and prints it `xxd`-style.
//!
//! `cargo run -p pnd-format --example tiny_file -- [OUT.pnd]` (default: a temporary file).

#[path = "../tests/common/mod.rs"]
mod common;

use pnd_format::{WriteOptions, write_mixture};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let path = std::env::args_os().nth(1).map(Into::into).unwrap_or_else(|| dir.path().join("tiny.pnd"));
    let (meta, el, nodes) = common::tiny();
    write_mixture(&path, &meta, &el, &nodes, &WriteOptions::default())?;
    let bytes = std::fs::read(&path)?;
    for (i, line) in bytes.chunks(16).enumerate() {
        let hex: Vec<String> = line.chunks(2).map(|p| p.iter().map(|b| format!("{b:02x}")).collect()).collect();
        let text: String = line.iter().map(|&b| if b.is_ascii_graphic() || b == b' ' { b as char } else { '.' }).collect();
        println!("{:08x}: {:<40} {text}", i * 16, hex.join(" "));
    }
    Ok(())
}
