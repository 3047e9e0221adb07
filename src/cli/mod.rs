//! The command line: flags turned into the library's options, files read and written, and what
//! the job says printed.

mod args;
mod copy_ahead;
mod filter;
mod inputs;
mod inspect;
mod output;
mod preview;
mod print;
mod project;
mod slic3r_env;

use crate::Error;

/// Why a command line did not run to its end.
#[derive(Debug)]
pub enum Failure {
    /// What clap says of the arguments: a usage error, or the help or version asked for.
    Args(clap::Error),
    Job(Error),
}

impl From<Error> for Failure {
    fn from(error: Error) -> Self {
        Failure::Job(error)
    }
}

/// Runs the command line `args` (the program's name first), never exiting the process: the
/// binary turns what comes back into its output and exit status.
pub fn run(args: impl IntoIterator<Item = std::ffi::OsString>) -> Result<(), Failure> {
    let ran = match args::parse(args).map_err(Failure::Args)? {
        args::Invocation::Project(args) => project::run(&args),
        args::Invocation::Filter(args) => filter::run(&args),
        args::Invocation::Inspect(args) => inspect::run(&args),
        args::Invocation::InspectPrint(args) => inspect::run_print(&args),
        args::Invocation::Print(args) => print::run(&args),
        args::Invocation::Printers(args) => print::list(&args),
        args::Invocation::ProbePlan(args) => print::probe_plan(&args),
        args::Invocation::Patterns => {
            output::write_output(None, |w| w.write_all(crate::pattern::catalog::listing().as_bytes()))
        }
    };
    Ok(ran?)
}
