//! [`Fast`]: the crate's own iceoryx2 service variant. Everything is `ipc::Service`'s except
//! the event, whose trigger is a futex in shared memory ([`trigger`]) instead of a Unix
//! datagram socket: a wake-up is an atomic add plus, when the listener sleeps, one
//! `FUTEX_WAKE`; no `sendto`, and no socket descriptor per listener in the notifier.
//!
//! Only the run-wide `world/tick-fast` event uses it (built-in agents listen there). External
//! agents (the Python SDK on the `iceoryx2` PyPI wheel, `--agent-cmd`) speak the standard
//! `ipc` variant and listen on `world/tick`; the world notifies both every tick. A futex
//! listener has no descriptor, so it cannot join an epoll WaitSet: the world keeps its own
//! `world/wake` listener in `ipc`.
use core::fmt::Debug;

use iceoryx2::service::ipc;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::trigger::State;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

pub mod board;
pub mod trigger;

use trigger::{FutexHandle, FutexWaiter, FutexWord};

type FutexStorage =
    dynamic_storage::posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexWord>>;

/// The futex-backed event (iceoryx2's counting bit set of event ids, a futex to wake).
pub type FutexEvent = EventImpl<
    RelocatableCountingBitSet,
    FutexWord,
    FutexStorage,
    FutexHandle<RelocatableCountingBitSet, FutexStorage>,
    FutexWaiter<RelocatableCountingBitSet, FutexStorage>,
>;

/// `ipc::Service` with the futex event (see the module doc).
#[derive(Debug, Clone)]
pub struct Fast {}

impl iceoryx2::service::Service for Fast {
    type StaticStorage = <ipc::Service as iceoryx2::service::Service>::StaticStorage;
    type ConfigSerializer = <ipc::Service as iceoryx2::service::Service>::ConfigSerializer;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = <ipc::Service as iceoryx2::service::Service>::Bag;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = <ipc::Service as iceoryx2::service::Service>::ServiceNameHasher;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = <ipc::Service as iceoryx2::service::Service>::Connection;
    type Event = FutexEvent;
    type Monitoring = <ipc::Service as iceoryx2::service::Service>::Monitoring;
    type Reactor = <ipc::Service as iceoryx2::service::Service>::Reactor;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = <ipc::Service as iceoryx2::service::Service>::UniqueId;
}

impl iceoryx2::service::internal::ServiceInternal<Fast> for Fast {}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use iceoryx2::prelude::*;

    use super::Fast;
    use crate::protocol;

    /// A node of the futex variant under a run id of its own, removed at the end.
    fn with_node(tag: &str, f: impl FnOnce(&Node<Fast>)) {
        let run_id = format!("t-futex-{tag}-{}", std::process::id());
        let config = protocol::run_config(&run_id).expect("run id");
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Fast>()
            .expect("node");
        f(&node);
        drop(node);
        let _ = std::fs::remove_dir_all(protocol::run_root(&run_id));
        let prefix = protocol::run_prefix(&run_id);
        for e in std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
        {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }

    #[test]
    fn a_sleeping_listener_is_woken_by_a_notification_from_another_thread() {
        with_node("wake", |node| {
            let service = node
                .service_builder(&protocol::tick_fast().expect("name"))
                .event()
                .create()
                .expect("service");
            let listener = service.listener_builder().create().expect("listener");
            std::thread::scope(|s| {
                s.spawn(|| {
                    let notifier = service
                        .notifier_builder()
                        .default_event_id(EventId::new(7))
                        .create()
                        .expect("notifier");
                    // Late enough that the listener is asleep in FUTEX_WAIT most of the time;
                    // the test holds either way (the sequence check covers an early notify).
                    std::thread::sleep(Duration::from_millis(20));
                    notifier.notify().expect("notify");
                });
                let mut ids = Vec::new();
                // Bounded: a lost wake-up ends the wait at its 10 s timeout. That it ended
                // before is what "woken" means here (not a speed goal: 20 ms vs 10 s).
                let started = std::time::Instant::now();
                listener
                    .timed_wait(|a| ids.push(a.id.as_value()), Duration::from_secs(10))
                    .expect("wait");
                assert!(
                    started.elapsed() < Duration::from_secs(9),
                    "the listener slept until its timeout: the notification did not wake it"
                );
                assert_eq!(ids, vec![7], "the notification's event id");
            });
        });
    }

    #[test]
    fn a_notification_before_the_wait_is_kept_and_a_quiet_wait_times_out_empty() {
        with_node("keep", |node| {
            let service = node
                .service_builder(&protocol::tick_fast().expect("name"))
                .event()
                .create()
                .expect("service");
            let listener = service.listener_builder().create().expect("listener");
            let notifier = service
                .notifier_builder()
                .default_event_id(EventId::new(3))
                .create()
                .expect("notifier");
            let mut ids = Vec::new();
            listener
                .timed_wait(|a| ids.push(a.id.as_value()), Duration::from_millis(50))
                .expect("quiet wait");
            assert!(ids.is_empty(), "nothing was notified yet: {ids:?}");
            notifier.notify().expect("notify");
            notifier.notify().expect("notify twice: coalesced");
            listener
                .timed_wait(|a| ids.push(a.id.as_value()), Duration::from_secs(10))
                .expect("wait");
            assert_eq!(ids, vec![3], "one pending id, kept across the gap");
            ids.clear();
            listener
                .timed_wait(|a| ids.push(a.id.as_value()), Duration::from_millis(20))
                .expect("wait after the drain");
            assert!(ids.is_empty(), "the drained wake-up is gone: {ids:?}");
        });
    }
}
