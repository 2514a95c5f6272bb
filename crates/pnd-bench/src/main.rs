//! `pnd-bench`: the speed-against-accuracy suite (see docs/results.md).

fn main() {
    eprintln!("pnd-bench: not implemented yet");
    std::process::exit(2);
}
