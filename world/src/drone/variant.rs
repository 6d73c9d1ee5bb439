//! [`Drone`]: the world's iceoryx2 service variant for a drone's own services. It is
//! `ipc::Service` with every shared-memory object (data segments, dynamic configs,
//! connections, event bit sets) kept as a file of the node's root path instead of in the one
//! flat `/dev/shm` that `shm_open` knows.
//!
//! Why: a sandboxed agent's `/dev/shm` is its drone's folder of the run root and nothing
//! else (orchestrator/sandbox, `view.rs`), so no agent can open another drone's segments.
//! The agent speaks the standard `ipc` variant (the Python wheel knows no other); its
//! `shm_open("/x")` lands in `<drone folder>/x`, which is the file this variant opens at
//! `<root>/x` with the root path set to the drone folder. iceoryx2's `file` and
//! `posix_shared_memory` storages share the layout (the same `Data<T>` header, the version
//! word written last) and both wait for the creator's initialisation before they map, so
//! either side may create a segment first (tested in `tests::ipc_and_drone_share_segments`).
//! Its static storage is `ipc`'s file storage without a descriptor kept open
//! ([`super::lean_static`]).
use core::fmt::Debug;

use iceoryx2::service::ipc;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::event::trigger::unix_datagram_socket::GenericUnixDatagramSocketTrigger;
use iceoryx2_cal::event::trigger::State;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

type IpcService = ipc::Service;

/// `ipc`'s event (a Unix datagram socket and a counting bit set) with its bit set in a file.
pub type DroneEvent = GenericUnixDatagramSocketTrigger<
    RelocatableCountingBitSet,
    dynamic_storage::file::Storage<State<RelocatableCountingBitSet, ()>>,
>;

/// `ipc::Service` with its shared memory in files of the root path (see the module doc).
#[derive(Debug, Clone)]
pub struct Drone {}

impl iceoryx2::service::Service for Drone {
    type StaticStorage = super::lean_static::LeanStatic;
    type ConfigSerializer = <IpcService as iceoryx2::service::Service>::ConfigSerializer;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::file::Storage<T>;
    type Bag = <IpcService as iceoryx2::service::Service>::Bag;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::file::Storage<T>;
    type ServiceNameHasher = <IpcService as iceoryx2::service::Service>::ServiceNameHasher;
    type SharedMemory = shared_memory::file::Memory<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::dynamic::DynamicMemory<
        PoolAllocator,
        shared_memory::file::Memory<PoolAllocator>,
    >;
    type Connection = zero_copy_connection::file::Connection;
    type Event = DroneEvent;
    type Monitoring = <IpcService as iceoryx2::service::Service>::Monitoring;
    type Reactor = <IpcService as iceoryx2::service::Service>::Reactor;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::file::Storage<KeyType>;
    type BlackboardPayload = shared_memory::file::Memory<BumpAllocator>;
    type UniqueId = <IpcService as iceoryx2::service::Service>::UniqueId;
}

impl iceoryx2::service::internal::ServiceInternal<Drone> for Drone {}
