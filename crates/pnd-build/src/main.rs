use clap::Parser;

fn main() {
    let cli = pnd_build::cli::Cli::parse();
    if let Err(e) = pnd_build::cli::run(&cli) {
        eprintln!("pnd-build: error: {e}");
        std::process::exit(1);
    }
}
