//! The run's progress line (indicatif): tick, ticks/s, arrived, lost and ETA.
//!
//! Shown on stderr only when it is wanted (`enabled`: not `--quiet`/`--json`) and stdout is a
//! terminal. When stderr is not a terminal (a batch job's log) a wanted progress is instead
//! one plain line per tenth of the run and a last one when it ends, without colour codes.
//! Otherwise every call is a no-op on a hidden bar, so the run loop can call it
//! unconditionally. The rate (and the ETA from it) counts from the flight's first tick: the
//! line is made before the world and the agents start, which takes seconds at scale.
use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use indicatif::{HumanDuration, ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// A progress line for one run.
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
    visible: bool,
    drones: usize,
    /// `arrived << 32 | lost` of the last update.
    last: AtomicU64,
    /// Ticks done at the last update.
    done: AtomicU64,
    clock: Arc<FlightClock>,
    /// Plain log lines instead of the bar (stderr is not a terminal).
    plain: Option<PlainLines>,
}

/// When the first tick was done, and how many were done then.
#[derive(Debug, Default)]
struct FlightClock {
    first: OnceLock<(Instant, u64)>,
}

impl FlightClock {
    /// Notes `done` ticks now, if they are the first.
    fn mark(&self, done: u64) {
        if done > 0 {
            self.first.get_or_init(|| (Instant::now(), done));
        }
    }

    /// Ticks per second from the first tick to `done` ticks at `now`; none before a second
    /// tick.
    fn rate_at(&self, done: u64, now: Instant) -> Option<f64> {
        let &(at, first) = self.first.get()?;
        let s = now.saturating_duration_since(at).as_secs_f64();
        (done > first && s > 0.0).then(|| (done - first) as f64 / s)
    }

    fn rate(&self, done: u64) -> Option<f64> {
        self.rate_at(done, Instant::now())
    }
}

/// `312 ticks/s`, or `- ticks/s` before there is a rate.
fn rate_text(rate: Option<f64>) -> String {
    match rate {
        Some(r) => format!("{r:.0} ticks/s"),
        None => "- ticks/s".to_string(),
    }
}

/// One line per `step_ticks` to stderr, and a last one.
#[derive(Debug)]
struct PlainLines {
    total_ticks: u64,
    step_ticks: u64,
    next_tick: AtomicU64,
    ended: AtomicBool,
}

impl PlainLines {
    fn new(total_ticks: u64) -> PlainLines {
        let step_ticks = (total_ticks / 10).max(1);
        PlainLines {
            total_ticks,
            step_ticks,
            next_tick: AtomicU64::new(step_ticks),
            ended: AtomicBool::new(false),
        }
    }

    /// The line after `done` ticks, when a step boundary was crossed.
    fn line(&self, done: u64, rate: Option<f64>, message: &str) -> Option<String> {
        let next = self.next_tick.load(Ordering::Relaxed);
        if done < next {
            return None;
        }
        self.next_tick.store(
            done - done % self.step_ticks + self.step_ticks,
            Ordering::Relaxed,
        );
        Some(format!(
            "{} run: tick {done}/{}  {}  {message}",
            crate::provenance::program(),
            self.total_ticks,
            rate_text(rate)
        ))
    }

    /// The last line, once: where the run ended (before its tick limit, or at it) and the
    /// flight's rate over the whole flight.
    fn last(&self, done: u64, rate: Option<f64>, message: &str) -> Option<String> {
        if self.ended.swap(true, Ordering::Relaxed) {
            return None;
        }
        Some(format!(
            "{} run: ended at tick {done}/{}  {}  {message}",
            crate::provenance::program(),
            self.total_ticks,
            rate_text(rate)
        ))
    }
}

/// Writes a line to stderr; a closed stderr is not worth a panic.
fn say(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

const TEMPLATE: &str =
    "{spinner:.cyan} tick {pos:>6}/{len} [{bar:32.cyan/blue}] {tps:>10}  {msg}  ETA {flight_eta}";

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
        let clock = Arc::new(FlightClock::default());
        if visible {
            // indicatif's own rate and ETA count from the bar's creation, start-up included.
            let (tps, eta) = (clock.clone(), clock.clone());
            let style = ProgressStyle::with_template(TEMPLATE)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .with_key(
                    "tps",
                    move |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                        let _ = write!(w, "{}", rate_text(tps.rate(state.pos())));
                    },
                )
                .with_key(
                    "flight_eta",
                    move |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                        let left = state.len().unwrap_or(0).saturating_sub(state.pos());
                        let _ = match eta.rate(state.pos()) {
                            Some(r) => write!(
                                w,
                                "{}",
                                HumanDuration(Duration::from_secs_f64(left as f64 / r))
                            ),
                            None => write!(w, "-"),
                        };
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
            last: AtomicU64::new(0),
            done: AtomicU64::new(0),
            clock,
            plain: None,
        };
        p.bar.set_message(p.message(0, 0));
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

    /// The message of the last update.
    fn last_message(&self) -> String {
        let key = self.last.load(Ordering::Relaxed);
        self.message((key >> 32) as usize, (key & 0xffff_ffff) as usize)
    }

    /// After `done` ticks (the last one numbered `done - 1`), with `arrived` drones arrived
    /// and `lost` agents lost so far.
    pub fn update(&self, done: u64, arrived: usize, lost: usize) {
        self.clock.mark(done);
        self.done.store(done, Ordering::Relaxed);
        let key = ((arrived as u64 & 0xffff_ffff) << 32) | (lost as u64 & 0xffff_ffff);
        let changed = self.last.swap(key, Ordering::Relaxed) != key;
        if let Some(plain) = &self.plain {
            let rate = self.clock.rate(done);
            if let Some(line) = plain.line(done, rate, &self.message(arrived, lost)) {
                say(&line);
            }
            return;
        }
        if !self.visible {
            return;
        }
        self.bar
            .set_position(done.min(self.bar.length().unwrap_or(u64::MAX)));
        if changed {
            self.bar.set_message(self.message(arrived, lost));
        }
    }

    /// Ends the line, leaving its last state on screen (a run that ended before its tick
    /// limit shows the ticks it flew, as a full bar); plain lines end with where it ended.
    pub fn finish(&self) {
        self.end_plain();
        if self.visible {
            self.bar.set_length(self.bar.position().max(1));
            self.bar.finish();
        }
    }

    /// The plain lines' last line, once.
    fn end_plain(&self) {
        if let Some(plain) = &self.plain {
            let done = self.done.load(Ordering::Relaxed);
            if let Some(line) = plain.last(done, self.clock.rate(done), &self.last_message()) {
                say(&line);
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        // A run that failed still says where it stopped.
        self.end_plain();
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
        for t in 1..=100 {
            p.update(t, (t / 25) as usize, 0);
        }
        p.finish();
    }

    #[test]
    fn plain_lines_come_once_per_tenth_without_colour_then_a_last_one() {
        let p = PlainLines::new(800);
        let lines: Vec<String> = (1..=240)
            .filter_map(|done| p.line(done, Some(312.4), "arrived 8/8  lost 0"))
            .collect();
        assert_eq!(lines.len(), 3, "{lines:?}");
        assert_eq!(
            lines[0],
            "swarm run: tick 80/800  312 ticks/s  arrived 8/8  lost 0"
        );
        // The run ended at 240 of 800 ticks: the last line says so, once.
        let last = p.last(240, Some(300.0), "arrived 8/8  lost 0");
        assert_eq!(
            last.as_deref(),
            Some("swarm run: ended at tick 240/800  300 ticks/s  arrived 8/8  lost 0")
        );
        assert_eq!(p.last(240, None, "m"), None);
        assert!(lines.iter().all(|l| !l.contains('\u{1b}')));
        // A jump over several steps gives one line, then the next boundary.
        let q = PlainLines::new(100);
        assert!(q
            .line(35, None, "m")
            .is_some_and(|l| l.contains(" - ticks/s ")));
        assert!(q.line(39, None, "m").is_none());
        assert!(q.line(40, None, "m").is_some());
    }

    #[test]
    fn the_rate_counts_from_the_first_tick_not_from_start_up() {
        let clock = FlightClock::default();
        assert_eq!(clock.rate_at(10, Instant::now()), None);
        // No tick yet (start-up): nothing is marked.
        clock.mark(0);
        assert!(clock.first.get().is_none());
        clock.mark(1);
        let &(first_at, first) = clock.first.get().expect("marked");
        assert_eq!(first, 1);
        clock.mark(50);
        assert_eq!(
            clock.first.get(),
            Some(&(first_at, 1)),
            "the first tick stays"
        );
        assert_eq!(clock.rate_at(1, first_at + Duration::from_secs(3)), None);
        let rate = clock.rate_at(201, first_at + Duration::from_secs(2));
        assert_eq!(rate, Some(100.0));
    }

    #[test]
    fn a_plain_progress_remembers_the_last_update_for_its_last_line() {
        let mut p = Progress::with_visibility(800, 8, false);
        p.plain = Some(PlainLines::new(800));
        p.update(1, 0, 0);
        p.update(240, 8, 1);
        assert_eq!(p.done.load(Ordering::Relaxed), 240);
        assert_eq!(p.last_message(), "arrived 8/8  lost 1");
        p.finish();
        let plain = p.plain.as_ref().expect("plain");
        assert!(
            plain.ended.load(Ordering::Relaxed),
            "finish wrote the last line"
        );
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
        assert_eq!(p.bar.position(), 0, "no tick before the first");
        p.update(10, 2, 1);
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
        q.update(30, 2, 0);
        q.finish();
        assert_eq!((q.bar.position(), q.bar.length()), (30, Some(30)));
    }
}
