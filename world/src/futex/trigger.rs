//! A futex as an iceoryx2 event trigger: the listener sleeps in `FUTEX_WAIT` on a 32-bit
//! sequence word in the event's shared memory, a notifier bumps the word and calls
//! `FUTEX_WAKE` only when the listener sleeps. No socket, no datagram, no descriptor kept.
//!
//! iceoryx2 0.10's own semaphore trigger waits with a timeout by polling (10 000
//! `sched_yield`s, then sleeps of 100 µs), which 64 agents on two cores cannot afford; this
//! one sleeps in the kernel until woken or timed out.
#![allow(unsafe_code)]

use core::fmt::Debug;
use core::marker::PhantomData;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::time::Duration;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;

use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_system_types::file_name::FileName;
use iceoryx2_bb_system_types::path::Path;
use iceoryx2_cal::dynamic_storage::DynamicStorage;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};

/// The trigger's state in the event's shared memory.
#[derive(Debug)]
#[repr(C)]
pub struct FutexWord {
    /// Bumped by every notification that reaches the trigger; the futex word.
    sequence: AtomicU32,
    /// 1 while the listener sleeps (or is about to): only then does a notifier make the
    /// `FUTEX_WAKE` system call.
    sleeping: AtomicU32,
}

// SAFETY: two atomics, no pointers: valid in any process that maps the memory.
unsafe impl ZeroCopySend for FutexWord {}

/// `futex(2)` on a word shared between processes (no `FUTEX_PRIVATE_FLAG`).
pub(super) fn futex(
    word: &AtomicU32,
    op: libc::c_int,
    value: u32,
    timeout: Option<Duration>,
) -> libc::c_long {
    let spec = timeout.map(|t| libc::timespec {
        tv_sec: t.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: t.subsec_nanos() as libc::c_long,
    });
    let spec_ptr = spec
        .as_ref()
        .map_or(std::ptr::null(), |s| s as *const libc::timespec);
    // SAFETY: `word` is a live, aligned 32-bit atomic; the kernel only reads it (WAIT) or
    // uses its address as a key (WAKE); `spec_ptr` is null or points to a live timespec.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            op,
            value,
            spec_ptr,
            std::ptr::null::<u32>(),
            0u32,
        )
    }
}

/// The notifier side: bump and, if the listener sleeps, wake it.
#[derive(Debug)]
pub struct FutexHandle<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> {
    word: *const FutexWord,
    _data: PhantomData<(E, Storage)>,
}

// SAFETY: the pointer targets atomics in shared memory that the owning iceoryx2 notifier
// keeps mapped for the handle's lifetime (the handle lives inside that notifier).
unsafe impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> Send
    for FutexHandle<E, Storage>
{
}
// SAFETY: as for Send; every access is atomic.
unsafe impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> Sync
    for FutexHandle<E, Storage>
{
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> Abandonable
    for FutexHandle<E, Storage>
{
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>>
    HandlerInterface<E, FutexWord, Storage> for FutexHandle<E, Storage>
{
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &FutexWord,
    ) -> Result<Self, NotifierOpenError> {
        Ok(Self {
            word: mgmt as *const FutexWord,
            _data: PhantomData,
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        // SAFETY: see the Send impl: the shared memory outlives the handle.
        let word = unsafe { &*self.word };
        // SeqCst on both sides: either this load sees the listener's `sleeping`, or the
        // listener's re-check sees the new sequence (and FUTEX_WAIT itself re-checks it).
        word.sequence.fetch_add(1, Ordering::SeqCst);
        if word.sleeping.load(Ordering::SeqCst) != 0 {
            futex(&word.sequence, libc::FUTEX_WAKE, u32::MAX >> 1, None);
        }
        Ok(())
    }
}

/// The listener side: sleeps until the sequence moves past the last one it saw.
#[derive(Debug)]
pub struct FutexWaiter<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> {
    word: *const FutexWord,
    /// The sequence up to which notifications were consumed (this process only).
    seen: AtomicU32,
    _data: PhantomData<(E, Storage)>,
}

// SAFETY: as for FutexHandle (the owning iceoryx2 listener keeps the storage mapped).
unsafe impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> Send
    for FutexWaiter<E, Storage>
{
}
// SAFETY: as for Send; every access is atomic.
unsafe impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> Sync
    for FutexWaiter<E, Storage>
{
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> Abandonable
    for FutexWaiter<E, Storage>
{
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>> FutexWaiter<E, Storage> {
    fn word(&self) -> &FutexWord {
        // SAFETY: see the Send impl.
        unsafe { &*self.word }
    }

    /// Sleeps until notified or `timeout` passed (None = forever). A timeout is no error,
    /// as for iceoryx2's own triggers: the caller finds no event.
    fn wait(&self, timeout: Option<Duration>) -> Result<(), ListenerWaitError> {
        let word = self.word();
        let seen = self.seen.load(Ordering::Relaxed);
        let deadline = timeout.map(|t| Instant::now() + t);
        loop {
            let now = word.sequence.load(Ordering::SeqCst);
            if now != seen {
                self.seen.store(now, Ordering::Relaxed);
                return Ok(());
            }
            let remaining = match deadline {
                Some(d) => match d.checked_duration_since(Instant::now()) {
                    Some(r) if !r.is_zero() => Some(r),
                    _ => return Ok(()),
                },
                None => None,
            };
            word.sleeping.store(1, Ordering::SeqCst);
            let rc = if word.sequence.load(Ordering::SeqCst) == seen {
                futex(&word.sequence, libc::FUTEX_WAIT, seen, remaining)
            } else {
                0
            };
            word.sleeping.store(0, Ordering::SeqCst);
            if rc == -1 {
                match std::io::Error::last_os_error().raw_os_error() {
                    Some(libc::EINTR) => return Err(ListenerWaitError::InterruptSignal),
                    Some(libc::EAGAIN) | Some(libc::ETIMEDOUT) => {}
                    _ => return Err(ListenerWaitError::InternalFailure),
                }
            }
        }
    }
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexWord>>>
    WaiterInterface<E, FutexWord, Storage> for FutexWaiter<E, Storage>
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(
        _name: &FileName,
        _config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        // Nothing outside the event's shared memory, which iceoryx2 removes itself.
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexWord>,
    ) -> Result<Self, ListenerCreateError> {
        let word = mgmt.write(FutexWord {
            sequence: AtomicU32::new(0),
            sleeping: AtomicU32::new(0),
        });
        Ok(Self {
            word: word as *const FutexWord,
            seen: AtomicU32::new(0),
            _data: PhantomData,
        })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.empty_buffer()
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.wait(Some(timeout))
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.wait(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        // The event ids live in iceoryx2's bit set; here only the wake-ups are consumed.
        self.seen.store(
            self.word().sequence.load(Ordering::SeqCst),
            Ordering::Relaxed,
        );
        Ok(())
    }
}
