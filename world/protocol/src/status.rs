//! Names of the `DRONE_*` status codes: the one wording the recording, the Foxglove scene
//! and the report use.
use super::report::{DRONE_ARRIVED, DRONE_CRASHED, DRONE_FLYING, DRONE_LOST, DRONE_REMOVED};

/// Name of a `DRONE_*` status code (`"unknown"` for any other value).
pub fn status_name(status: u8) -> &'static str {
    match status {
        DRONE_FLYING => "flying",
        DRONE_ARRIVED => "arrived",
        DRONE_LOST => "lost",
        DRONE_REMOVED => "removed",
        DRONE_CRASHED => "crashed",
        _ => "unknown",
    }
}
