//! The hypervisor's steal time (`/proc/stat`): the share of the machine's CPU time that
//! the host gave to someone else while a case ran. On a shared VM it moves every figure of
//! a bench row, so each row carries it: compare rows only at similar steal.

/// Cumulative CPU times of all CPUs (the `cpu` line of `/proc/stat`), in clock ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CpuTimes {
    /// Every field of the line summed.
    pub total: u64,
    /// The `steal` field (the eighth).
    pub steal: u64,
}

/// Parses the first line of `/proc/stat` (`cpu  user nice system idle iowait irq softirq
/// steal guest guest_nice`); None when it is not such a line. Guest time is already part of
/// user time, so the two guest fields are left out of the total.
pub fn parse(stat: &str) -> Option<CpuTimes> {
    let line = stat.lines().next()?;
    let mut fields = line.split_whitespace();
    if fields.next()? != "cpu" {
        return None;
    }
    let values: Vec<u64> = fields.map(|f| f.parse().ok()).collect::<Option<_>>()?;
    if values.len() < 8 {
        return None;
    }
    Some(CpuTimes {
        total: values.iter().take(8).sum(),
        steal: values[7],
    })
}

/// The CPU times now; None where `/proc/stat` cannot be read.
pub fn now() -> Option<CpuTimes> {
    parse(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// Steal between two readings, percent of all CPU time; NaN when either is missing.
pub fn steal_pct(before: Option<CpuTimes>, after: Option<CpuTimes>) -> f64 {
    match (before, after) {
        (Some(b), Some(a)) if a.total > b.total => {
            100.0 * a.steal.saturating_sub(b.steal) as f64 / (a.total - b.total) as f64
        }
        _ => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_cpu_line_and_computes_the_share() {
        let before = parse("cpu  100 0 50 800 10 0 5 35 0 0\ncpu0 1 2 3\n").expect("cpu line");
        assert_eq!(before.total, 1000);
        assert_eq!(before.steal, 35);
        let after = parse("cpu  200 0 100 1500 10 0 5 185 7 0\n").expect("cpu line");
        // 1000 more ticks, 150 of them stolen.
        assert!((steal_pct(Some(before), Some(after)) - 15.0).abs() < 1e-9);
    }

    #[test]
    fn refuses_what_is_not_a_cpu_line() {
        assert_eq!(parse("cpu0 1 2 3 4 5 6 7 8\n"), None);
        assert_eq!(parse("cpu  1 2 3\n"), None);
        assert_eq!(parse("cpu  1 2 x 4 5 6 7 8\n"), None);
        assert_eq!(parse(""), None);
        assert!(steal_pct(None, parse("cpu  1 1 1 1 1 1 1 1\n")).is_nan());
        let same = parse("cpu  1 1 1 1 1 1 1 1\n");
        assert!(steal_pct(same, same).is_nan(), "no time passed");
    }

    #[test]
    fn reads_this_machine() {
        let t = now().expect("/proc/stat on Linux");
        assert!(t.total > 0 && t.steal <= t.total);
    }
}
