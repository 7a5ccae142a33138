//! The `spinoff` command line.

mod cli;

fn main() {
    let args = <cli::Args as clap::Parser>::parse();
    if let Err(e) = cli::run(args) {
        eprintln!("spinoff: error: {e}");
        std::process::exit(e.exit_code());
    }
}
