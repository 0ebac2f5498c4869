//! `vinebank`: the command-line edge of the project. Only this crate knows
//! clap and anyhow; everything it runs lives in the pure crates.

/// Writes one line to stderr in a single `write` call, so that the lines of
/// the processes `vinebank up` starts on one shared stderr never interleave
/// (`eprintln!` writes a line in pieces, and two agents stopping together
/// mixed theirs).
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut line = format!($($arg)*);
        line.push('\n');
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }};
}

mod cli;
mod commands;
mod shared;
mod tuning;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(a) => a,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand)
            {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // One clear line: clap's first line, without the usage block.
            let rendered = e.render().to_string();
            let first = rendered.lines().find(|l| !l.trim().is_empty()).unwrap_or("error: bad arguments");
            say!("{first} (see `vinebank --help`)");
            return ExitCode::from(2);
        }
    };
    // What Zenoh drops on receipt (a message past the bank's size limit) it
    // tells only at trace level: counted and said here instead.
    let pid = std::process::id();
    vinebank_zenoh::install_refusal_watch(move |line| say!("vinebank {pid}: {line}"));
    match args.run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // anyhow's alternate form puts the whole cause chain on one line.
            say!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
