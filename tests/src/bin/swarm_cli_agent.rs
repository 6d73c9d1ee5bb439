//! The lean agent beside the test package's `swarm-e2e-cli` (as `swarm-agent` is beside
//! `swarm`), so the end-to-end runs fly it (swarm_runtime::lean).
fn main() -> std::process::ExitCode {
    swarm_cli::lean::entry()
}
