//! `crona` itself (crona-cli's `main`), as the tests start it.

fn main() -> std::process::ExitCode {
    crona_cli::main()
}
