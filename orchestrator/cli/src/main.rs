//! `swarm`: the one binary for every role (`run`, and the `world` and `agent` processes it
//! spawns by re-executing itself).
fn main() -> std::process::ExitCode {
    swarm_cli::entry()
}
