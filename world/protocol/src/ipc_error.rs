//! The one error of a failed iceoryx2 operation, shared by the world, the agents and the
//! orchestrator: what was attempted, and iceoryx2's own error kept as the source (every
//! iceoryx2 0.10 error implements `std::error::Error`), so callers match on its type,
//! never on its text.
use std::error::Error;
use std::fmt;

/// An iceoryx2 operation that failed.
#[derive(Debug)]
pub struct IpcError {
    /// What was attempted (e.g. "open the sense service").
    pub op: &'static str,
    /// The drone whose channel it was, if any (named in the message).
    pub drone: Option<u32>,
    /// iceoryx2's error (or another library error on the way, e.g. a bad service name).
    pub source: Box<dyn Error + Send + Sync>,
}

impl IpcError {
    /// `op` failed with `source`.
    pub fn new(op: &'static str, source: impl Error + Send + Sync + 'static) -> Self {
        IpcError {
            op,
            drone: None,
            source: Box::new(source),
        }
    }

    /// `op` on drone `drone`'s channels failed with `source`.
    pub fn drone(drone: u32, op: &'static str, source: impl Error + Send + Sync + 'static) -> Self {
        IpcError {
            drone: Some(drone),
            ..IpcError::new(op, source)
        }
    }

    /// The source as the iceoryx2 error type `E`, to match on its variant.
    pub fn source_as<E: Error + 'static>(&self) -> Option<&E> {
        self.source.downcast_ref::<E>()
    }
}

impl fmt::Display for IpcError {
    /// One line: `drone 3: iceoryx2: send frame failed: <iceoryx2's own Display>`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(d) = self.drone {
            write!(f, "drone {d}: ")?;
        }
        write!(f, "iceoryx2: {} failed: {}", self.op, self.source)
    }
}

impl Error for IpcError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        Some(self.source.as_ref())
    }
}

/// `.ipc("open the sense service")?` on any library result: the one way every process
/// names a failed iceoryx2 operation (each error type converts from [`IpcError`]).
pub trait IpcContext<T> {
    /// The error as an [`IpcError`] of `op`.
    fn ipc(self, op: &'static str) -> Result<T, IpcError>;
    /// The error as an [`IpcError`] of `op` on drone `drone`'s channels.
    fn ipc_for(self, drone: u32, op: &'static str) -> Result<T, IpcError>;
}

impl<T, E: Error + Send + Sync + 'static> IpcContext<T> for Result<T, E> {
    fn ipc(self, op: &'static str) -> Result<T, IpcError> {
        self.map_err(|e| IpcError::new(op, e))
    }

    fn ipc_for(self, drone: u32, op: &'static str) -> Result<T, IpcError> {
        self.map_err(|e| IpcError::drone(drone, op, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::port::listener::ListenerWaitError;

    #[test]
    fn the_message_is_one_line_naming_the_drone_and_the_operation() {
        let e = IpcError::drone(3, "wait for frame", ListenerWaitError::InternalFailure);
        let text = e.to_string();
        assert!(
            text.starts_with("drone 3: iceoryx2: wait for frame failed: "),
            "{text}"
        );
        assert!(!text.contains('\n'), "{text}");
        assert_eq!(
            e.source_as::<ListenerWaitError>(),
            Some(&ListenerWaitError::InternalFailure)
        );
    }
}
