//! # p2sim
//!
//! For: the command-line tool over the libraries. Depends on: every p2sim crate; the only
//! crate with clap, indicatif, anyhow and terminal output.
//!
//! Errors print one line on stderr and exit with code 2; a closed stdout
//! (`p2sim list | head -1`) ends the program quietly with code 0.

use std::io::Write;
use std::process::ExitCode;

use clap::Parser;
use out::ClosedStdout;

mod cli;
mod identify;
mod logs;
mod out;
mod progress;

// Every component crate is named: `inventory` keeps the registrations of a crate only when
// the binary names it (the registry test in tests/cli.rs checks the kinds).
use plant_driver as _;
use plant_drivetrain as _;
use plant_emachine as _;
use plant_engine as _;
use plant_ess as _;
use plant_soft_ecus as _;

/// Longest error line printed, characters (a message quoting a whole file stays readable).
const MAX_ERROR_CHARS: usize = 2000;

fn main() -> ExitCode {
    let cli = match cli::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version go to stdout (exit 0), usage errors to stderr (exit 2).
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<ClosedStdout>().is_some() => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the chain of causes joined, long quoted text clipped.
            let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            let line = plant_core::text::clip_quoted(&msg.join(": ").replace('\n', " "));
            let line = plant_core::text::clip_to(&line, MAX_ERROR_CHARS);
            let _ = writeln!(std::io::stderr().lock(), "error: {line}");
            ExitCode::from(2)
        }
    }
}
