//! The command line's [`Console`]: results on standard output, notes on standard error, and
//! progress as a bar on standard error when it is a terminal — a run's bar only after one
//! second (short runs draw nothing), a sweep's at once. `--quiet` hides the bars; the notes
//! a study sends (a journal line dropped, an interruption) are shown even then.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use spacemanip_study::console::{Console, Progress};

/// How long a run goes before its bar appears.
const RUN_BAR_DELAY: Duration = Duration::from_secs(1);

/// Bars on a terminal unless quiet.
pub(crate) struct Terminal {
    bars: bool,
    start: Instant,
    bar: Mutex<Option<ProgressBar>>,
}

impl Terminal {
    /// A console whose bars show unless `quiet` or standard error is not a terminal.
    pub(crate) fn new(quiet: bool) -> Self {
        Self {
            bars: !quiet && std::io::stderr().is_terminal(),
            start: Instant::now(),
            bar: Mutex::new(None),
        }
    }

    fn bar(template: &str, len: u64) -> ProgressBar {
        let bar = ProgressBar::new(len);
        bar.set_style(ProgressStyle::with_template(template).expect("static template"));
        bar
    }
}

impl Console for Terminal {
    fn result(&self, line: &str) {
        // A closed pipe (`| head`) ends the listing, not the command.
        let _ = writeln!(std::io::stdout().lock(), "{line}");
    }

    fn note(&self, line: &str) {
        match self.bar.lock().ok().as_deref() {
            Some(Some(bar)) => bar.suspend(|| eprintln!("{line}")),
            _ => eprintln!("{line}"),
        }
    }

    fn progress(&self, progress: Progress) {
        if !self.bars {
            return;
        }
        let Ok(mut slot) = self.bar.lock() else {
            return;
        };
        match progress {
            Progress::Time { t, t_end } => {
                if slot.is_none() && self.start.elapsed() > RUN_BAR_DELAY {
                    *slot = Some(Self::bar(
                        "{bar:40} {percent:>3}% t = {msg} s, ETA {eta}",
                        1000,
                    ));
                }
                if let Some(bar) = slot.as_ref() {
                    bar.set_position((1000.0 * t / t_end) as u64);
                    bar.set_message(format!("{t:.2}"));
                }
            }
            Progress::Runs { done, total } => {
                let bar = slot.get_or_insert_with(|| {
                    Self::bar(
                        "{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
                        total,
                    )
                });
                bar.set_position(done);
            }
            Progress::Finished => {
                if let Some(bar) = slot.take() {
                    bar.finish_and_clear();
                }
            }
        }
    }
}
