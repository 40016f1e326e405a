//! `supervisor`: the command users run. Subcommands live in `cli`.

mod bench_plant;
mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
