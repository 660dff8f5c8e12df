//! Progress on long runs: a bar with ETA on a terminal, plain lines otherwise (logs, CI).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Plain-line mode prints at most one line per this interval.
const PLAIN_INTERVAL: Duration = Duration::from_secs(10);

/// Progress of a long run: a bar on a terminal, a line every 10 s otherwise, nothing when quiet.
pub struct Reporter {
    quiet: bool,
    bar: Option<ProgressBar>,
    plain: bool,
    label: String,
    total: Option<u64>,
    last: Instant,
    started: Instant,
    /// The position at the phase's first `set` (work done before this invocation), so that
    /// the ETA comes from this invocation's rate.
    base: Option<u64>,
    /// An ETA given by the caller ([`Reporter::set_eta`]), printed instead of the reporter's
    /// own on plain lines (a terminal's bar keeps its own estimate).
    eta: Option<f64>,
}

impl Reporter {
    /// A reporter; `quiet` prints nothing.
    pub fn new(quiet: bool) -> Self {
        let plain = !std::io::stderr().is_terminal();
        Reporter {
            quiet,
            bar: None,
            plain,
            label: String::new(),
            total: None,
            last: Instant::now(),
            started: Instant::now(),
            base: None,
            eta: None,
        }
    }

    /// Begin a phase; `total` enables a bar with ETA.
    pub fn start(&mut self, label: &str, total: Option<u64>) {
        self.label = label.to_string();
        self.total = total;
        self.started = Instant::now();
        self.last = Instant::now();
        (self.base, self.eta) = (None, None);
        if self.quiet {
            return;
        }
        if self.plain {
            eprintln!("{label} ...");
            return;
        }
        let bar = match total {
            Some(t) => ProgressBar::new(t).with_style(
                ProgressStyle::with_template("{msg:<24} [{bar:30}] {pos}/{len} {per_sec} ETA {eta}")
                    .expect("valid template")
                    .progress_chars("=> "),
            ),
            None => ProgressBar::new_spinner(),
        };
        bar.set_message(label.to_string());
        bar.enable_steady_tick(Duration::from_millis(200));
        self.bar = Some(bar);
    }

    /// Progress within the phase.
    pub fn set(&mut self, pos: u64) {
        if self.quiet {
            return;
        }
        let base = *self.base.get_or_insert(pos);
        if let Some(b) = &self.bar {
            b.set_position(pos);
            if pos == base {
                // Work done before this invocation (a resumed run): not part of the rate.
                b.reset_eta();
            }
        } else if self.plain && self.last.elapsed() >= PLAIN_INTERVAL {
            self.last = Instant::now();
            let el = self.started.elapsed().as_secs_f64();
            match self.total {
                Some(t) if pos > base || self.eta.is_some() => {
                    let eta = self.eta.unwrap_or(el * (t.saturating_sub(pos)) as f64 / (pos - base) as f64);
                    eprintln!("{}: {pos}/{t} ({:.0} %), ETA {:.0} s", self.label, 100.0 * pos as f64 / t as f64, eta);
                }
                Some(t) => eprintln!("{}: {pos}/{t}", self.label),
                None => eprintln!("{}: {pos}", self.label),
            }
        }
    }

    /// Progress with the caller's own estimate of the time left (s).
    pub fn set_eta(&mut self, pos: u64, eta_s: f64) {
        self.eta = Some(eta_s);
        self.set(pos);
    }

    /// A status message (spinner text, or a plain line at most every interval).
    pub fn message(&mut self, msg: &str) {
        if self.quiet {
            return;
        }
        if let Some(b) = &self.bar {
            b.set_message(format!("{}: {msg}", self.label));
        } else if self.plain && self.last.elapsed() >= PLAIN_INTERVAL {
            self.last = Instant::now();
            eprintln!("{}: {msg}", self.label);
        }
    }

    /// A line that always prints (unless quiet), above any bar.
    pub fn line(&self, msg: &str) {
        if self.quiet {
            return;
        }
        match &self.bar {
            Some(b) => b.println(msg),
            None => eprintln!("{msg}"),
        }
    }

    /// End the phase with a summary line.
    pub fn finish(&mut self, msg: &str) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
        if !self.quiet {
            eprintln!("{msg}");
        }
    }
}
