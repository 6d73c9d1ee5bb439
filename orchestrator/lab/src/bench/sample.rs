//! Resource sampling of a running multi-process case: the peak RSS of the world and of the
//! agents, and the world's open file descriptors, read from /proc while the run flies.
//!
//! The sampler shares the machine with the run it measures: at N = 256, reading every
//! agent's `status` and listing the world's ~3 000 descriptors every 100 ms took 4 % of
//! the two vCPUs (a system-wide `perf record`, 2026-12-20). So the peaks come from the
//! kernel's own high-water mark (`VmHWM`), which needs no frequent reads, and the sampler
//! reads often only while the run starts (the descriptor peak is at admission), then
//! once a second.
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Peaks seen while the run flew.
#[derive(Debug, Clone, Copy, Default)]
pub struct Resources {
    /// World peak RSS, KiB.
    pub world_rss_kib: u64,
    /// Mean over agents of each agent's peak RSS, KiB.
    pub agent_rss_kib: u64,
    /// World open file descriptors (peak).
    pub world_fds: u64,
}

/// How long the sampler reads at its fast interval before slowing down.
const FAST_FOR: Duration = Duration::from_secs(3);
/// The slow interval, once the run flies.
const SLOW_EVERY: Duration = Duration::from_secs(1);

/// Peak resident set so far (the kernel's high-water mark), KiB; 0 once the process is gone.
fn rss_kib(pid: u64) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

fn fds(pid: u64) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count() as u64)
}

/// Samples the processes named in `run_dir/run.json` every `every` for the first
/// [`FAST_FOR`] after they appear, then every [`SLOW_EVERY`], until `stop` is set.
pub fn spawn_sampler(
    run_dir: PathBuf,
    stop: Arc<AtomicBool>,
    every: Duration,
) -> std::thread::JoinHandle<Resources> {
    std::thread::spawn(move || {
        let mut since: Option<Instant> = None;
        let mut pids: Option<(u64, Vec<u64>)> = None;
        let mut peak_agents: Vec<u64> = Vec::new();
        let mut r = Resources::default();
        while !stop.load(Ordering::Relaxed) {
            if pids.is_none() {
                pids = read_pids(&run_dir);
                since = pids.as_ref().map(|_| Instant::now());
            }
            if let Some((world, agents)) = &pids {
                r.world_rss_kib = r.world_rss_kib.max(rss_kib(*world));
                r.world_fds = r.world_fds.max(fds(*world));
                peak_agents.resize(agents.len(), 0);
                for (k, a) in agents.iter().enumerate() {
                    peak_agents[k] = peak_agents[k].max(rss_kib(*a));
                }
            }
            let slow = since.is_some_and(|t| t.elapsed() > FAST_FOR);
            sleep_unless_stopped(if slow { SLOW_EVERY.max(every) } else { every }, &stop);
        }
        let live: Vec<u64> = peak_agents.into_iter().filter(|&v| v > 0).collect();
        if !live.is_empty() {
            r.agent_rss_kib = live.iter().sum::<u64>() / live.len() as u64;
        }
        r
    })
}

/// Sleeps `d` in short steps, returning early once `stop` is set (the case is over).
fn sleep_unless_stopped(d: Duration, stop: &AtomicBool) {
    let step = Duration::from_millis(20);
    let until = Instant::now() + d;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now >= until {
            return;
        }
        std::thread::sleep(step.min(until - now));
    }
}

fn read_pids(dir: &Path) -> Option<(u64, Vec<u64>)> {
    let text = std::fs::read_to_string(dir.join("run.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let world = v["world_pid"].as_u64()?;
    let agents = v["agent_pids"]
        .as_array()?
        .iter()
        .filter_map(|p| p.as_u64())
        .collect();
    Some((world, agents))
}
