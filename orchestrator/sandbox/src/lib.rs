//! The agent sandbox. Agents are untrusted code: every process started for a drone runs
//! inside namespaces (user, network, IPC, mount, pid), sees only a filesystem view built for
//! it, is confined by Landlock (filesystem, TCP, signal and abstract-socket scopes) and a
//! seccomp filter, holds only stdio and its token pipe, and has resource limits.
//!
//! The orchestrator builds a [`SandboxSpec`] per agent and spawns this executable's hidden
//! `sandbox` role with it ([`launch::run`]), which sets everything up and then `exec`s the
//! agent. [`launch::probe`] tries every layer once per run, so the run records each layer's
//! state and `--isolation strict` can refuse to fly before any agent starts. The threat
//! model and what each layer does and does not stop: docs/isolation.md.
mod filter;
mod fs_rules;
pub mod launch;
mod limits;
mod ns;
pub mod plan;
mod report;
mod spec;
mod view;

pub use report::{IsolationReport, LayerState};
pub use spec::{Bind, Isolation, IsolationParseError, Layer, Limits, SandboxSpec, ISOLATION_ENV};

/// Set by the orchestrator on the `swarm` processes it spawns: its pid (the same name as
/// `swarm_world::session::PARENT_PID_ENV`; a test pins that).
pub const PARENT_PID_ENV: &str = "SWARM_PARENT_PID";
