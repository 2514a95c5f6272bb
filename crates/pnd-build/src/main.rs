//! `pnd-build`: bake normal maps into `.pnd` mixtures, generate test maps, inspect and query
//! `.pnd` files. A thin binary over `pnd-bake` and `pnd-query`: argument parsing and validation
//! ([`cli`]), the report of `inspect` ([`inspect`]), progress bars ([`progress`]) and the P-NDF
//! commands ([`query`]). Usage in `docs/pnd-build.md`.

mod cli;
mod inspect;
mod progress;
mod query;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    // Temporary files of unfinished writes are removed on SIGTERM, SIGHUP and SIGINT.
    if let Err(e) = pnd_format::atomic::remove_temporaries_on_signals() {
        eprintln!("warning: cannot install the signal handler: {e}");
    }
    if let Err(e) = cli::run(&args) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
