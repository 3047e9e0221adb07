//! The `conformal` binary: parses the command line, runs the job, prints any error once.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("conformal: {error}");
            ExitCode::FAILURE
        }
    }
}
