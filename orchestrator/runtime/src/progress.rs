//! The run's progress line (indicatif): tick, ticks/s, arrived, lost and ETA.
//!
//! Shown on stderr only when it is wanted (`enabled`: not `--quiet`/`--json`) and stdout is a
//! terminal; otherwise every call is a no-op on a hidden bar, so the run loop can call it
//! unconditionally.
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// A progress line for one run.
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
    visible: bool,
    drones: usize,
    /// `arrived << 32 | lost` of the last message, to rebuild it only when it changes.
    last: AtomicU64,
}

const TEMPLATE: &str =
    "{spinner:.cyan} tick {pos:>6}/{len} [{bar:32.cyan/blue}] {tps:>10}  {msg}  ETA {eta}";

impl Progress {
    /// A progress line for `total_ticks` ticks of `drones` drones; hidden when `enabled` is
    /// false or stdout is not a terminal.
    pub fn new(total_ticks: u64, drones: usize, enabled: bool) -> Progress {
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
