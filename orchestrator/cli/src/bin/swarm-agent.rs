//! `swarm-agent`: the lean agent executable `swarm run` spawns for every drone (the sandbox
//! launcher and the built-in agent; swarm_cli::lean).
fn main() -> std::process::ExitCode {
    swarm_cli::lean::entry()
}
