fn main() -> std::process::ExitCode {
    tait::cli::main()
}
