//! `crona`: the command-line tool of the crona benchmark (crona-cli).

fn main() -> std::process::ExitCode {
    crona_cli::main()
}
