fn main() {
    eprintln!("render: not implemented yet");
    std::process::exit(2);
}
