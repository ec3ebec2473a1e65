//! Progress lines for a command whose standard error is not a terminal (a
//! batch job, `nohup`, a pipe to a file): one line per task at a fixed wall
//! interval, as LAMMPS prints its thermo output. On a terminal the bars of
//! [`crate::driver::progress_bar`] are drawn instead; `--quiet` silences
//! both. The program sets the interval once ([`print_lines_every`]).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The interval in milliseconds; 0 = no lines.
static EVERY_MS: AtomicU64 = AtomicU64::new(0);

/// Lines every `every` from now on, or none.
pub fn print_lines_every(every: Option<Duration>) {
    let ms = every.map_or(0, |d| (d.as_millis() as u64).max(1));
    EVERY_MS.store(ms, Ordering::Relaxed);
}

fn interval() -> Option<Duration> {
    Some(EVERY_MS.load(Ordering::Relaxed)).filter(|&ms| ms > 0).map(Duration::from_millis)
}

/// The progress lines of one task (an engine run, a state's preparation).
pub struct Lines {
    task: String,
    started: Instant,
    last: Instant,
    last_count: u64,
    every: Option<Duration>,
}

impl Lines {
    pub fn new(task: impl Into<String>) -> Self {
        let now = Instant::now();
        Self { task: task.into(), started: now, last: now, last_count: 0, every: interval() }
    }

    /// Prints a line when the interval has passed since the last one:
    /// the task, `tau` (0 while preparing the state; `t` where τ is
    /// undefined, r = 1), the count of `unit` (collisions, steps) so far,
    /// its rate over the interval, and the time left estimated from the
    /// fraction `done` of the task.
    pub fn tick(&mut self, tau: Option<f64>, t: f64, unit: &str, count: u64, done: f64) {
        let Some(every) = self.every else { return };
        let now = Instant::now();
        let since = now.duration_since(self.last);
        if since < every {
            return;
        }
        let rate = count.saturating_sub(self.last_count) as f64 / since.as_secs_f64();
        let elapsed = now.duration_since(self.started).as_secs_f64();
        let left = if done > 0.0 && done.is_finite() {
            format_seconds(elapsed * (1.0 - done.min(1.0)) / done)
        } else {
            "?".to_string()
        };
        let time = match tau {
            Some(tau) => format!("tau={tau:.6}"),
            None => format!("tau=n/a t={t:.6}"),
        };
        eprintln!("hardsoft: {}: {time} {unit}={count} rate={rate:.4e}/s left={left}", self.task);
        self.last = now;
        self.last_count = count;
    }
}

/// `1h02m03s`, `4m05s`, `6s`.
fn format_seconds(s: f64) -> String {
    let s = s.round() as u64;
    match (s / 3600, (s / 60) % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn time_left_reads_in_hours_minutes_and_seconds() {
        assert_eq!(super::format_seconds(6.4), "6s");
        assert_eq!(super::format_seconds(245.0), "4m05s");
        assert_eq!(super::format_seconds(3723.0), "1h02m03s");
    }
}
