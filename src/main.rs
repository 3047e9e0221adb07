//! The `conformal` binary: parses the command line, runs the job, prints any error once.

use std::process::ExitCode;

fn main() -> ExitCode {
    match conformal::cli::run(std::env::args_os()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("conformal: {error}");
            ExitCode::FAILURE
        }
    }
}
