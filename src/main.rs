//! The `msos` binary: parse, run, print the error chain, exit with a meaningful code.

fn main() -> std::process::ExitCode {
    msos::cli::main()
}
