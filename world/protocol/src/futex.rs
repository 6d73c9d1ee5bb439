//! The `futex(2)` system call on a word in shared memory (the tick board's).
use std::sync::atomic::AtomicU32;
use std::time::Duration;

/// `futex(2)` on a word shared between processes (no `FUTEX_PRIVATE_FLAG`).
pub(crate) fn futex(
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
