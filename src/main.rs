//! The `stickslip` command line; see `stickslip --help`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
