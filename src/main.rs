//! The `vpr` command: a thin shell over the `vpr` library (see `cli`).
//!
//! Writing to a closed pipe (`vpr query … | head -2`) ends the process as it
//! ends `cat` or `grep`: killed by SIGPIPE, which the shell reports as exit
//! status 141, with nothing printed. Rust programs ignore SIGPIPE by default,
//! so every `println!` after the reader has gone would panic instead; the
//! default action is restored before anything is written.

mod cli;

fn main() {
    restore_sigpipe();
    std::process::exit(cli::main());
}

#[cfg(unix)]
fn restore_sigpipe() {
    // SAFETY: called first in `main`, before any other thread exists;
    // SIG_DFL is a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn restore_sigpipe() {}
