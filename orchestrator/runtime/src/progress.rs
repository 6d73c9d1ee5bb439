//! The run's progress line (indicatif): tick, ticks/s, arrived, lost and ETA.
//!
//! Shown on stderr only when it is wanted (`enabled`: not `--quiet`/`--json`) and stdout is a
//! terminal. When stderr is not a terminal (a batch job's log) a wanted progress is instead
//! one plain line per tenth of the run, without colour codes. Otherwise every call is a no-op
//! on a hidden bar, so the run loop can call it unconditionally.
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// A progress line for one run.
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
    visible: bool,
    drones: usize,
    /// `arrived << 32 | lost` of the last message, to rebuild it only when it changes.
    last: AtomicU64,
    /// Plain log lines instead of the bar (stderr is not a terminal).
    plain: Option<PlainLines>,
}

/// One line per `step_ticks` to stderr.
#[derive(Debug)]
struct PlainLines {
    total_ticks: u64,
    step_ticks: u64,
    next_tick: AtomicU64,
    started: Instant,
}

impl PlainLines {
    fn new(total_ticks: u64) -> PlainLines {
        let step_ticks = (total_ticks / 10).max(1);
        PlainLines {
            total_ticks,
            step_ticks,
            next_tick: AtomicU64::new(step_ticks),
            started: Instant::now(),
        }
    }

    /// The line after `done` ticks, when a step boundary was crossed.
    fn line(&self, done: u64, message: &str) -> Option<String> {
        let next = self.next_tick.load(Ordering::Relaxed);
        if done < next {
            return None;
        }
        self.next_tick.store(
            done - done % self.step_ticks + self.step_ticks,
            Ordering::Relaxed,
        );
        let elapsed_s = self.started.elapsed().as_secs_f64();
        Some(format!(
            "swarm run: tick {done}/{}  {:.0} ticks/s  {message}",
            self.total_ticks,
            done as f64 / elapsed_s.max(1e-9)
        ))
    }
}

const TEMPLATE: &str =
    "{spinner:.cyan} tick {pos:>6}/{len} [{bar:32.cyan/blue}] {tps:>10}  {msg}  ETA {eta}";

impl Progress {
    /// A progress line for `total_ticks` ticks of `drones` drones; hidden when `enabled` is
    /// false or stdout is not a terminal.
    pub fn new(total_ticks: u64, drones: usize, enabled: bool) -> Progress {
        if enabled && !std::io::stderr().is_terminal() {
            let mut p = Self::with_visibility(total_ticks, drones, false);
            p.plain = Some(PlainLines::new(total_ticks));
            return p;
        }
        Self::for_output(
            total_ticks,
            drones,
            enabled,
            std::io::stdout().is_terminal(),
        )
    }

    /// As [`Progress::new`], with whether stdout is a terminal given (so both cases are
    /// testable on any host).
    fn for_output(total_ticks: u64, drones: usize, enabled: bool, is_terminal: bool) -> Progress {
        Self::with_visibility(total_ticks, drones, enabled && is_terminal)
    }

    fn with_visibility(total_ticks: u64, drones: usize, visible: bool) -> Progress {
        let bar = if visible {
            ProgressBar::with_draw_target(Some(total_ticks), ProgressDrawTarget::stderr_with_hz(8))
        } else {
            ProgressBar::hidden()
        };
        if visible {
            let style = ProgressStyle::with_template(TEMPLATE)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .with_key(
                    "tps",
                    |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{:.0} ticks/s", state.per_sec());
                    },
                )
                .progress_chars("=> ");
            bar.set_style(style);
            bar.enable_steady_tick(Duration::from_millis(250));
        }
        let p = Progress {
            bar,
            visible,
            drones,
            last: AtomicU64::new(u64::MAX),
            plain: None,
        };
        p.update(0, 0, 0);
        p
    }

    /// Whether the line is drawn at all.
    pub fn is_visible(&self) -> bool {
        self.visible
    }

    /// The message part of the line.
    fn message(&self, arrived: usize, lost: usize) -> String {
        format!("arrived {arrived}/{}  lost {lost}", self.drones)
    }

    /// After tick `tick` (0-based: `tick + 1` ticks done), with `arrived` drones arrived and
    /// `lost` agents lost so far.
    pub fn update(&self, tick: u64, arrived: usize, lost: usize) {
        if let Some(plain) = &self.plain {
            if let Some(line) = plain.line(tick.saturating_add(1), &self.message(arrived, lost)) {
                eprintln!("{line}");
            }
            return;
        }
        if !self.visible {
            return;
        }
        self.bar.set_position(
            tick.saturating_add(1)
                .min(self.bar.length().unwrap_or(u64::MAX)),
        );
        let key = ((arrived as u64 & 0xffff_ffff) << 32) | (lost as u64 & 0xffff_ffff);
        if self.last.swap(key, Ordering::Relaxed) != key {
            self.bar.set_message(self.message(arrived, lost));
        }
    }

    /// Ends the line, leaving its last state on screen (a run that ended before its tick
    /// limit shows the ticks it flew, as a full bar).
    pub fn finish(&self) {
        if self.visible {
            self.bar.set_length(self.bar.position().max(1));
            self.bar.finish();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if self.visible && !self.bar.is_finished() {
            self.bar.abandon();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disabled_progress_is_hidden_and_harmless() {
        let p = Progress::new(100, 4, false);
        assert!(!p.is_visible());
        for t in 0..100 {
            p.update(t, (t / 25) as usize, 0);
        }
        p.finish();
    }

    #[test]
    fn plain_lines_come_once_per_tenth_without_colour() {
        let p = PlainLines::new(100);
        let lines: Vec<String> = (1..=100)
            .filter_map(|done| p.line(done, "arrived 1/2  lost 0"))
            .collect();
        assert_eq!(lines.len(), 10, "{lines:?}");
        assert!(
            lines[0].starts_with("swarm run: tick 10/100 "),
            "{}",
            lines[0]
        );
        assert!(lines.iter().all(|l| !l.contains('\u{1b}')));
        // A jump over several steps gives one line, then the next boundary.
        let q = PlainLines::new(100);
        assert!(q.line(35, "m").is_some());
        assert!(q.line(39, "m").is_none());
        assert!(q.line(40, "m").is_some());
    }

    #[test]
    fn not_a_terminal_hides_it() {
        // Shown only when wanted and stdout is a terminal; the terminal check is injected,
        // so every case is checked whatever the host's stdout is.
        for (enabled, is_terminal, visible) in [
            (true, true, true),
            (true, false, false),
            (false, true, false),
            (false, false, false),
        ] {
            let p = Progress::for_output(10, 1, enabled, is_terminal);
            if visible {
                p.bar.set_draw_target(ProgressDrawTarget::hidden());
            }
            assert_eq!(
                p.is_visible(),
                visible,
                "enabled {enabled}, terminal {is_terminal}"
            );
        }
    }

    #[test]
    fn visible_progress_tracks_ticks_and_message() {
        let p = Progress::with_visibility(50, 8, true);
        p.bar.set_draw_target(ProgressDrawTarget::hidden());
        p.update(9, 2, 1);
        assert_eq!(p.bar.position(), 10);
        assert_eq!(p.bar.message(), "arrived 2/8  lost 1");
        p.update(60, 8, 1);
        assert_eq!(p.bar.position(), 50);
        assert_eq!(p.bar.message(), "arrived 8/8  lost 1");
        p.finish();
        assert!(p.bar.is_finished());
        // A run that ends early shows the ticks it flew.
        let q = Progress::with_visibility(100, 2, true);
        q.bar.set_draw_target(ProgressDrawTarget::hidden());
        q.update(29, 2, 0);
        q.finish();
        assert_eq!((q.bar.position(), q.bar.length()), (30, Some(30)));
    }
}
