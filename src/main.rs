//! The `cubli` binary: the library's command line with the built-in controllers.

fn main() -> std::process::ExitCode {
    cubli::cli::main()
}
