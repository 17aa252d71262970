//! The `vpr` command: a thin shell over the `vpr` library (see `cli`).

mod cli;

fn main() {
    std::process::exit(cli::main());
}
