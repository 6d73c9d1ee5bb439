//! Realtime priorities of the world's pacing thread: SCHED_FIFO, CPU affinity and
//! mlockall, each tried once when a realtime run starts and never fatal (an unprivileged
//! process is refused with EPERM and flies on). What was applied or refused is written to
//! `realtime-priorities.json` in the run folder; the orchestrator copies it into the
//! run's metrics (`realtime_priorities`).
use std::collections::BTreeMap;
use std::path::Path;

/// The SCHED_FIFO priority of the pacing thread: low among 1..=99, so the kernel's own
/// realtime threads (interrupt threads run at 50) still preempt it. The thread blocks
/// between ticks and the kernel's realtime throttling (`sched_rt_runtime_us`) bounds it
/// anyway, so agents cannot starve.
pub const FIFO_PRIORITY: i32 = 10;

/// The file the world writes in the run folder.
pub const FILE: &str = "realtime-priorities.json";

fn outcome(rc: i32) -> String {
    if rc == 0 {
        "applied".into()
    } else {
        let e = std::io::Error::last_os_error();
        let name = match e.raw_os_error() {
            Some(libc::EPERM) => "EPERM".to_string(),
            Some(code) => format!("errno {code}"),
            None => "error".to_string(),
        };
        format!("refused ({name}: {e})")
    }
}

/// SCHED_FIFO for the calling thread only: SCHED_RESET_ON_FORK keeps threads and
/// processes it creates later at the normal policy.
fn sched_fifo() -> String {
    let param = libc::sched_param {
        sched_priority: FIFO_PRIORITY,
    };
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    #[allow(unsafe_code)]
    let rc = unsafe {
        libc::sched_setscheduler(0, libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK, &param)
    };
    outcome(rc)
}

/// Pins the calling thread to the last CPU it may run on (agents keep every CPU: the
/// world's thread does not migrate, so its cache stays warm).
fn affinity() -> String {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; the calls only read/write it.
    #[allow(unsafe_code)]
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let size = std::mem::size_of::<libc::cpu_set_t>();
        if libc::sched_getaffinity(0, size, &mut set) != 0 {
            return outcome(-1);
        }
        let Some(cpu) = (0..libc::CPU_SETSIZE as usize)
            .rev()
            .find(|&c| libc::CPU_ISSET(c, &set))
        else {
            return "refused (no CPU in the affinity mask)".into();
        };
        let mut one: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut one);
        let rc = libc::sched_setaffinity(0, size, &one);
        let r = outcome(rc);
        if rc == 0 {
            format!("{r} (cpu {cpu})")
        } else {
            r
        }
    }
}

/// Locks the world's memory (current and future pages), so no tick waits for a page fault.
/// Only tried without a memlock limit (root, CAP_IPC_LOCK or an unlimited
/// RLIMIT_MEMLOCK): under a finite limit MCL_FUTURE could make a later allocation fail.
fn mlockall() -> String {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid, writable rlimit; geteuid and mlockall take no pointers.
    #[allow(unsafe_code)]
    let (unlimited, root) = unsafe {
        let ok = libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut lim) == 0;
        (
            ok && lim.rlim_cur == libc::RLIM_INFINITY,
            libc::geteuid() == 0,
        )
    };
    if !(unlimited || root) {
        return format!(
            "refused (not tried: RLIMIT_MEMLOCK is {} bytes and the process is not root)",
            lim.rlim_cur
        );
    }
    // SAFETY: mlockall takes flags only.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    outcome(rc)
}

/// The environment variable that asks for SCHED_FIFO and the CPU pin (`1`).
pub const OPT_IN_ENV: &str = "SWARM_REALTIME_PRIORITIES";

/// Tries all three on the calling thread; returns `name → applied | refused (…)`.
///
/// SCHED_FIFO and the CPU pin are tried only when [`OPT_IN_ENV`] is `1`: on the 2-vCPU
/// machine of docs/performance.md they turned 0 deadline misses in 1 000 ticks at 50 Hz with
/// 64 agents into 19 400 (the pinned FIFO thread takes its core from the agents it waits
/// for). mlockall is always tried.
pub fn raise() -> BTreeMap<&'static str, String> {
    raise_with(std::env::var(OPT_IN_ENV).is_ok_and(|v| v == "1"))
}

/// [`raise`] with the opt-in given.
pub fn raise_with(fifo_and_pin: bool) -> BTreeMap<&'static str, String> {
    let not_requested =
        || format!("refused (not requested: set {OPT_IN_ENV}=1 to try it; docs/performance.md)");
    let (fifo, pin) = if fifo_and_pin {
        (sched_fifo(), affinity())
    } else {
        (not_requested(), not_requested())
    };
    BTreeMap::from([
        ("sched_fifo", fifo),
        ("cpu_affinity", pin),
        ("mlockall", mlockall()),
    ])
}

/// Tries all three and records the outcome in `run_dir` (a write failure is logged only:
/// priorities never fail a run).
pub fn raise_and_record(run_dir: &Path) {
    let got = raise();
    tracing::info!(?got, "realtime priorities");
    let text = serde_json::to_string_pretty(&got).unwrap_or_default();
    if let Err(e) = std::fs::write(run_dir.join(FILE), text) {
        tracing::warn!("cannot write {FILE}: {e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_priority_is_applied_or_refused_with_a_reason() {
        // Runs in a throw-away thread: the test process's other threads keep their policy.
        let got = std::thread::spawn(|| raise_with(true)).join().unwrap();
        assert_eq!(
            got.keys().copied().collect::<Vec<_>>(),
            ["cpu_affinity", "mlockall", "sched_fifo"]
        );
        for (k, v) in &got {
            assert!(
                v.starts_with("applied") || v.starts_with("refused ("),
                "{k}: {v}"
            );
        }
        // mlockall is process-wide: undo it so the test binary does not stay locked.
        // SAFETY: munlockall takes no arguments.
        #[allow(unsafe_code)]
        unsafe {
            libc::munlockall();
        }
    }
}
