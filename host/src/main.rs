//! The `active-irl` binary: see `active_irl::cli`.

fn main() {
    std::process::exit(active_irl::cli::main_with_args(std::env::args_os()));
}
