//! `p2sim`: the command-line tool. Errors print one line on stderr and exit with code 2.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = plant_testbenches::cli::Cli::parse();
    match plant_testbenches::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the chain of causes joined.
            let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            eprintln!("error: {}", msg.join(": "));
            ExitCode::from(2)
        }
    }
}
