//! The `swarm` CLI, built inside the test package so its integration tests can run it.
fn main() -> std::process::ExitCode {
    swarm_cli::entry()
}
