//! Command line of the cubli simulator: parses arguments, calls the library, maps errors to
//! messages and exit codes (2 for bad input, 1 for a failed run). The commands are in `cli`.

mod cli;

use std::process::ExitCode;

use clap::Parser;

use cubli::record::file;

use cli::{Cli, dispatch, say};

fn main() -> ExitCode {
    remove_temporaries_on_signal();
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            say(&format!("error: {e}"));
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// On SIGINT, SIGTERM or SIGHUP: removes this process's temporary files, ends the emulators
/// and controller processes it started, and exits with
/// 128 + the signal. Finished outputs, and files of earlier runs, are untouched.
fn remove_temporaries_on_signal() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let (n, _held) = file::remove_temporaries();
            cubli::link::end_peers();
            say(&format!(
                "\ninterrupted: {n} unfinished output file{} removed; finished files are untouched",
                if n == 1 { "" } else { "s" }
            ));
            std::process::exit(128 + signal);
        }
    });
}
