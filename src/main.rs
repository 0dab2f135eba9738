fn main() -> std::process::ExitCode {
    walker::cli::main()
}
