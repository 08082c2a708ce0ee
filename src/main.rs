use std::process::ExitCode;

fn main() -> ExitCode {
    garcia_twin::cli::main()
}
