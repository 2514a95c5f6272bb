fn main() {
    eprintln!("pnd-build: not implemented yet");
    std::process::exit(2);
}
