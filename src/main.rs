//! The `walker` command: flags parsed here (`cli`), the work done by the library.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
