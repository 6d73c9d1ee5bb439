//! The link's errors (one enum for the runner, its zenoh configuration and both sides).

/// A link that failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// An iceoryx2 operation failed.
    #[error(transparent)]
    Ipc(#[from] swarm_world::IpcError),
    /// zenoh refused its configuration or session.
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was done.
        what: String,
        /// zenoh's error.
        detail: String,
    },
    /// An endpoint is not `tcp/HOST:PORT`.
    #[error("link endpoint {endpoint:?} is not tcp/HOST:PORT")]
    BadEndpoint { endpoint: String },
    /// Bad input (a token file, a range, a run id).
    #[error("{0}")]
    Input(String),
    /// Spawning or reaping an agent failed.
    #[error(transparent)]
    Run(#[from] swarm_runtime::run::RunError),
}
