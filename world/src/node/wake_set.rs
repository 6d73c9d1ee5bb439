//! The world's one WaitSet over every drone's `drone/<i>/wake` listener, and which drone
//! each attachment is.
use std::collections::HashMap;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetAttachmentId, WaitSetGuard};

use super::WorldError;
use crate::drone::Drone;

/// Every drone's wake listener attached to the flight's WaitSet, and which drone each
/// attachment is.
pub struct WakeSet<'w, 'l> {
    listeners: &'l [Listener<Drone>],
    by_id: HashMap<WaitSetAttachmentId<Drone>, usize>,
    _guards: Vec<WaitSetGuard<'w, 'l, Drone>>,
}

impl<'w, 'l> WakeSet<'w, 'l> {
    /// Attaches every listener (drone order) to `waitset`.
    pub fn attach(
        waitset: &'w WaitSet<Drone>,
        listeners: &'l [Listener<Drone>],
    ) -> Result<Self, WorldError> {
        let mut by_id = HashMap::with_capacity(listeners.len());
        let mut guards = Vec::with_capacity(listeners.len());
        for (i, l) in listeners.iter().enumerate() {
            let guard = waitset.attach_notification(l).map_err(|e| {
                WorldError::Ipc(crate::IpcError::drone(
                    i as u32,
                    "attach the wake listener",
                    e,
                ))
            })?;
            by_id.insert(WaitSetAttachmentId::from_guard(&guard), i);
            guards.push(guard);
        }
        Ok(WakeSet {
            listeners,
            by_id,
            _guards: guards,
        })
    }

    /// The drone whose listener fired, its pending wake-ups consumed.
    pub(super) fn fired(&self, id: &WaitSetAttachmentId<Drone>) -> Option<usize> {
        let &i = self.by_id.get(id)?;
        let _ = self.listeners[i].try_wait(|_| {});
        Some(i)
    }
}
