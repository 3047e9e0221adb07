//! The command line: argument parsing and the wiring of the library's stages into jobs.

mod args;
mod cast;
mod filter;
mod inputs;
mod inspect;
mod output;
mod preview;
mod project;
mod report;
mod slic3r_env;

use conformal::Error;

pub fn run() -> Result<(), Error> {
    match args::parse() {
        args::Invocation::Project(args) => project::run(&args),
        args::Invocation::Filter(args) => filter::run(&args),
        args::Invocation::Inspect(args) => inspect::run(&args),
        args::Invocation::Patterns => {
            print!("{}", conformal::pattern::catalog::listing());
            Ok(())
        }
    }
}
