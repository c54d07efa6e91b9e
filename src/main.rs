//! The `pipeline` binary: parse the command line, run, map the outcome to an exit code
//! (0 ok, 1 a stage failed, 2 usage/config error).
fn main() -> std::process::ExitCode {
    granflow::cli::main_entry()
}
