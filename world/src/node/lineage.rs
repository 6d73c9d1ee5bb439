//! Process lineage for the ownership check: the orchestrator names the pid it spawned for a
//! drone, and a user's agent command may be a wrapper (`sh -c`, `python3 -m …`, `uv run …`)
//! whose child attaches. A node's process is accepted when it is that pid or a descendant
//! of it, read from the kernel's `/proc/<pid>/stat` parent chain, which no process can
//! forge (the pid in iceoryx2's node details is the claimant's own word). Pid reuse cannot
//! make a stranger a descendant: the chain is walked while the named process lives, and a
//! process's parent changes only to a reaper when its parent dies.

/// Longest parent chain walked (wrappers nest a few levels at most).
const MAX_DEPTH: usize = 32;

/// The parent pid of `pid`, from `/proc/<pid>/stat` (None if it is gone or unreadable).
pub fn parent_of(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // `pid (comm) state ppid …`: comm may hold spaces and parentheses, so split after the
    // last `)`.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(1)?.parse().ok()
}

/// True when process `pid` exists and is not a zombie (a killed agent not reaped yet has
/// released its iceoryx2 node, so it counts as dead, as in a node listing).
pub fn is_alive(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    let state = stat
        .rfind(')')
        .and_then(|at| stat[at + 1..].split_whitespace().next());
    !matches!(state, None | Some("Z") | Some("X"))
}

/// True when `pid` is `ancestor` or one of its descendants.
pub fn is_self_or_descendant(pid: u32, ancestor: u32) -> bool {
    if ancestor == 0 {
        return false;
    }
    let mut p = pid;
    for _ in 0..MAX_DEPTH {
        if p == ancestor {
            return true;
        }
        match parent_of(p) {
            Some(parent) if parent > 1 && parent != p => p = parent,
            _ => return false,
        }
    }
    false
}

/// Most descendants looked at under one sandbox launcher.
const MAX_DESCENDANTS: usize = 256;

/// The children of every thread of `pid` (`/proc/<pid>/task/<tid>/children`).
fn children_of(pid: u32) -> Vec<u32> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
        .flat_map(|text| {
            text.split_whitespace()
                .filter_map(|c| c.parse().ok())
                .collect::<Vec<u32>>()
        })
        .collect()
}

/// The innermost pid of `pid` (the last `NSpid` field: its pid in its own pid namespace),
/// when it is in a pid namespace below ours.
fn innermost_pid(pid: u32) -> Option<u32> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("NSpid:"))?;
    let fields: Vec<u32> = line[6..]
        .split_whitespace()
        .filter_map(|f| f.parse().ok())
        .collect();
    (fields.len() > 1).then(|| *fields.last().expect("two fields at least"))
}

/// The host pid of the process that calls itself `ns_pid` inside the pid namespace of a
/// sandboxed agent whose launcher is `ancestor` (an agent in its own pid namespace writes
/// that pid into its iceoryx2 node id): the descendant of `ancestor` whose innermost pid
/// is `ns_pid`. None when `ancestor` has no such descendant.
pub fn host_pid_in_sandbox(ns_pid: u32, ancestor: u32) -> Option<u32> {
    if ancestor == 0 {
        return None;
    }
    let mut queue = children_of(ancestor);
    let mut seen = 0;
    while let Some(p) = queue.pop() {
        seen += 1;
        if seen > MAX_DESCENDANTS {
            return None;
        }
        if innermost_pid(p) == Some(ns_pid) && is_alive(p) {
            return Some(p);
        }
        queue.extend(children_of(p));
    }
    None
}

/// True when the process a node names as `pid` is `ancestor`, a descendant of it, or a
/// process of the sandbox it launched.
pub fn belongs_to(pid: u32, ancestor: u32) -> bool {
    is_self_or_descendant(pid, ancestor) || host_pid_in_sandbox(pid, ancestor).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_descends_from_us_and_we_do_not_descend_from_it() {
        let me = std::process::id();
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .expect("spawn sleep");
        let pid = child.id();
        assert!(is_self_or_descendant(me, me));
        assert!(is_alive(me) && is_alive(pid));
        assert!(is_self_or_descendant(pid, me));
        assert!(!is_self_or_descendant(me, pid));
        assert!(!is_self_or_descendant(pid, 0));
        assert_eq!(parent_of(pid), Some(me));
        let _ = child.kill();
        // Killed but not reaped: a zombie, dead for the ownership check.
        for _ in 0..500 {
            if !is_alive(pid) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        assert!(!is_alive(pid), "a killed child is a zombie until reaped");
        let _ = child.wait();
        assert!(!is_self_or_descendant(pid, me), "a reaped child is gone");
    }
}
