//! The `render` binary: parse arguments, run, report errors.

use clap::Parser;

fn main() {
    let cli = render::cli::Cli::parse();
    if let Err(e) = render::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
