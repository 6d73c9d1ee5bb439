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
