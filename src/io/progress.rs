//! Progress of a run on rank 0: an indicatif bar when stderr is a terminal, plain periodic lines when it
//! is not (logs, CI), and a final summary line. `--quiet` turns all of it off.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Seconds between two plain progress lines.
pub const PLAIN_INTERVAL_S: f64 = 10.0;
/// The first plain line comes sooner, so a short run in a log shows its pace.
pub const PLAIN_FIRST_S: f64 = 5.0;
/// Bar ticks per simulated second of the case (the bar's length is end_time in these units).
const TICKS_PER_S: f64 = 1e6;

/// One progress sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sample {
    /// Simulated time, s.
    pub t: f64,
    pub step: u64,
    /// PPE iterations of the last step.
    pub ppe_iterations: usize,
    /// Roll angle, rad.
    pub phi: f64,
}

/// Rates derived from a sample and the elapsed wall time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    pub steps_per_s: f64,
    /// Wall seconds per simulated second.
    pub wall_per_sim_s: f64,
    /// Estimated wall seconds to the end time (NaN before the first step).
    pub eta_s: f64,
}

/// `origin`: the sample the run started from (zero, or the checkpoint a restart resumed), so a resumed
/// run's rates count only the steps it took itself.
pub fn rates(s: &Sample, origin: &Sample, end_time: f64, elapsed_s: f64) -> Rates {
    let el = elapsed_s.max(1e-9);
    let done = s.t - origin.t;
    let (wall_per_sim_s, eta_s) = if done > 0.0 {
        let w = el / done;
        (w, w * (end_time - s.t).max(0.0))
    } else {
        (f64::NAN, f64::NAN)
    };
    Rates {
        steps_per_s: s.step.saturating_sub(origin.step) as f64 / el,
        wall_per_sim_s,
        eta_s,
    }
}

/// `1h02m`, `3m05s`, `42s`; `?` when unknown.
pub fn format_duration(s: f64) -> String {
    if !s.is_finite() || s < 0.0 {
        return "?".into();
    }
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// The figures after the bar, or the whole plain line without its time prefix.
pub fn status_text(s: &Sample, origin: &Sample, end_time: f64, elapsed_s: f64) -> String {
    let r = rates(s, origin, end_time, elapsed_s);
    format!(
        "t = {:.4}/{:.3} s  step {}  {:.1} steps/s  {:.1} s wall per s  ETA {}  PPE its {}  phi {:.3} deg",
        s.t,
        end_time,
        s.step,
        r.steps_per_s,
        r.wall_per_sim_s,
        format_duration(r.eta_s),
        s.ppe_iterations,
        s.phi.to_degrees()
    )
}

/// The last line of a finished run.
pub fn summary_text(s: &Sample, origin: &Sample, end_time: f64, elapsed_s: f64) -> String {
    let r = rates(s, origin, end_time, elapsed_s);
    format!(
        "finished: t = {:.4}/{:.3} s, {} steps in {} wall ({:.1} steps/s, {:.1} s wall per simulated s), phi {:.3} deg",
        s.t,
        end_time,
        s.step,
        format_duration(elapsed_s),
        r.steps_per_s,
        r.wall_per_sim_s,
        s.phi.to_degrees()
    )
}

enum Mode {
    Off,
    Bar(ProgressBar),
    Plain { next_s: f64 },
}

/// Progress reporter. Create one on every rank; only the one made with `enabled` prints.
pub struct Progress {
    mode: Mode,
    end_time: f64,
    start: Instant,
    last_update: Instant,
    last: Sample,
    origin: Sample,
}

impl Progress {
    /// `enabled`: rank 0 and not `--quiet`. The bar is used when stderr is a terminal. `origin`: where
    /// the run starts (t = 0, or the checkpoint of a restart).
    pub fn new(enabled: bool, end_time: f64, origin: Sample) -> Progress {
        let mode = if !enabled {
            Mode::Off
        } else if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(
                Some((end_time * TICKS_PER_S).ceil().max(1.0) as u64),
                ProgressDrawTarget::stderr(),
            );
            let style = ProgressStyle::with_template("{bar:20.cyan/blue} {percent:>3}% {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style.progress_chars("=> "));
            Mode::Bar(bar)
        } else {
            Mode::Plain {
                next_s: PLAIN_FIRST_S,
            }
        };
        let now = Instant::now();
        Progress {
            mode,
            end_time,
            start: now,
            last_update: now,
            last: origin,
            origin,
        }
    }

    /// Called after every step; cheap when nothing is due.
    pub fn update(&mut self, s: Sample) {
        self.last = s;
        match &mut self.mode {
            Mode::Off => {}
            Mode::Bar(bar) => {
                // The message is rebuilt at most 10 times a second; indicatif redraws at its own rate.
                if self.last_update.elapsed() >= Duration::from_millis(100) {
                    self.last_update = Instant::now();
                    bar.set_position((s.t * TICKS_PER_S) as u64);
                    bar.set_message(status_text(
                        &s,
                        &self.origin,
                        self.end_time,
                        self.start.elapsed().as_secs_f64(),
                    ));
                }
            }
            Mode::Plain { next_s } => {
                let el = self.start.elapsed().as_secs_f64();
                if el >= *next_s {
                    *next_s = el + PLAIN_INTERVAL_S;
                    eprintln!("{}", status_text(&s, &self.origin, self.end_time, el));
                }
            }
        }
    }

    /// Clears the bar and prints the summary line.
    pub fn finish(mut self) {
        let el = self.start.elapsed().as_secs_f64();
        let line = summary_text(&self.last, &self.origin, self.end_time, el);
        match std::mem::replace(&mut self.mode, Mode::Off) {
            Mode::Off => {}
            Mode::Bar(bar) => {
                bar.finish_and_clear();
                eprintln!("{line}");
            }
            Mode::Plain { .. } => eprintln!("{line}"),
        }
    }
}

impl Drop for Progress {
    /// A run that stops on an error leaves the bar where it was, so the error starts on a new line.
    fn drop(&mut self) {
        if let Mode::Bar(bar) = &self.mode {
            bar.abandon();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_eta() {
        let s = Sample {
            t: 0.5,
            step: 2500,
            ppe_iterations: 4,
            phi: 0.1,
        };
        let r = rates(&s, &Sample::default(), 2.0, 10.0);
        assert_eq!(r.steps_per_s, 250.0);
        assert_eq!(r.wall_per_sim_s, 20.0);
        assert_eq!(r.eta_s, 30.0);
        let text = status_text(&s, &Sample::default(), 2.0, 10.0);
        assert!(text.contains("t = 0.5000/2.000 s"), "{text}");
        assert!(text.contains("ETA 30s"), "{text}");
        assert!(text.contains("PPE its 4"), "{text}");
        assert!(text.contains("phi 5.730 deg"), "{text}");
        // Before the first step there is no estimate.
        assert!(rates(&Sample::default(), &Sample::default(), 1.0, 1.0)
            .eta_s
            .is_nan());
        assert!(status_text(&Sample::default(), &Sample::default(), 1.0, 1.0).contains("ETA ?"));
        // A run resumed at t = 0.4 s, step 2000, counts only its own 500 steps and 0.1 s.
        let origin = Sample {
            t: 0.4,
            step: 2000,
            ..Sample::default()
        };
        let r = rates(&s, &origin, 2.0, 10.0);
        assert_eq!(r.steps_per_s, 50.0);
        assert!((r.wall_per_sim_s - 100.0).abs() < 1e-9);
        assert!((r.eta_s - 150.0).abs() < 1e-9);
    }

    #[test]
    fn durations() {
        assert_eq!(format_duration(42.4), "42s");
        assert_eq!(format_duration(185.0), "3m05s");
        assert_eq!(format_duration(3720.0), "1h02m");
        assert_eq!(format_duration(f64::NAN), "?");
    }
}
