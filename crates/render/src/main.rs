//! The `render` binary: parse arguments, run, report errors.

use clap::Parser;

fn main() {
    let cli = render::cli::Cli::parse();
    // Temporary files of unfinished writes (images, cache bakes) are removed on SIGTERM, SIGHUP
    // and SIGINT.
    if let Err(e) = pnd_format::atomic::remove_temporaries_on_signals() {
        eprintln!("warning: cannot install the signal handler: {e}");
    }
    if let Err(e) = render::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
