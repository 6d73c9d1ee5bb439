//! The world's one WaitSet over every drone's `drone/<i>/wake` listener, and which drone
//! each attachment is.
use std::collections::HashMap;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetAttachmentId, WaitSetGuard};

use super::WorldError;
use crate::drone::Drone;
use crate::IpcContext;

/// Every drone's wake listener attached to the flight's WaitSet, and which drone each
/// attachment is. Holds the WaitSet too: it has exactly these listeners attached.
pub struct WakeSet<'w, 'l> {
    waitset: &'w WaitSet<Drone>,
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
            let guard = waitset
                .attach_notification(l)
                .ipc_for(i as u32, "attach the wake listener")?;
            by_id.insert(WaitSetAttachmentId::from_guard(&guard), i);
            guards.push(guard);
        }
        Ok(WakeSet {
            waitset,
            listeners,
            by_id,
            _guards: guards,
        })
    }

    /// Waits up to `slice` for wake-ups; `on_wake` gets each drone whose listener fired.
    pub(super) fn wait(
        &self,
        slice: Duration,
        mut on_wake: impl FnMut(usize),
    ) -> Result<(), WorldError> {
        self.waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if let Some(i) = self.fired(&id) {
                        on_wake(i);
                    }
                    CallbackProgression::Continue
                },
                slice,
            )
            .ipc("wait for commands")?;
        Ok(())
    }

    /// The drone whose listener fired, its pending wake-ups consumed.
    fn fired(&self, id: &WaitSetAttachmentId<Drone>) -> Option<usize> {
        let &i = self.by_id.get(id)?;
        let _ = self.listeners[i].try_wait(|_| {});
        Some(i)
    }
}
