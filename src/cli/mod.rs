//! The command line: argument parsing and the wiring of the library's stages into jobs.

mod args;
mod filter;
mod inputs;
mod output;
mod project;
mod report;

use clap::Parser;
use conformal::Error;

pub fn run() -> Result<(), Error> {
    let cli = args::Cli::parse();
    match cli.command {
        Some(args::Command::Project(args)) => project::run(&args),
        None => filter::run(&cli.filter),
    }
}
