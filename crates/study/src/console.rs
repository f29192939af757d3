//! Where a study's words go. The studies never write to the process's standard streams or
//! draw on a terminal themselves: they hand each line of their result (a table's rows, a
//! listing), each note for the user (a warning, what an interruption left) and their
//! progress to a [`Console`] their caller chooses — the command line's draws bars on a
//! terminal (`spacemanip_cli`), [`Standard`] writes plain lines, [`Silent`] drops all.

use std::io::Write;

/// How far a study has got.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// One run has reached simulated time `t` of `t_end` `[s]` (reported every few hundred
    /// accepted steps).
    Time {
        /// Simulated time `[s]`.
        t: f64,
        /// The run's end `[s]`.
        t_end: f64,
    },
    /// `done` of a sweep's `total` runs are finished.
    Runs {
        /// Finished runs (resumed ones included).
        done: u64,
        /// All the sweep's runs.
        total: u64,
    },
    /// The work is over: whatever progress was shown goes.
    Finished,
}

/// The receiver of a study's result lines, notes and progress. Shared by a sweep's threads.
pub trait Console: Sync {
    /// One line of the result, without its newline (the command line's standard output).
    fn result(&self, line: &str);
    /// One line for the user beside the result: a warning, a notice (standard error).
    fn note(&self, line: &str);
    /// How far the work has got; ignored unless the console shows progress.
    fn progress(&self, _progress: Progress) {}
}

/// Plain lines on the standard streams (results on standard output, notes on standard
/// error), no progress: what a library caller that wants the command's text passes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Standard;

impl Console for Standard {
    fn result(&self, line: &str) {
        // A closed pipe (`| head`) ends the listing, not the study.
        let _ = writeln!(std::io::stdout().lock(), "{line}");
    }

    fn note(&self, line: &str) {
        let _ = writeln!(std::io::stderr().lock(), "{line}");
    }
}

/// Drops everything: a study whose files are all its caller reads.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Console for Silent {
    fn result(&self, _line: &str) {}

    fn note(&self, _line: &str) {}
}

#[cfg(test)]
pub(crate) mod testing {
    use std::sync::Mutex;

    use super::{Console, Progress};

    /// Keeps every line and progress report, in order, for a test to read.
    #[derive(Default)]
    pub(crate) struct Kept {
        pub(crate) results: Mutex<Vec<String>>,
        pub(crate) notes: Mutex<Vec<String>>,
        pub(crate) progress: Mutex<Vec<Progress>>,
    }

    impl Console for Kept {
        fn result(&self, line: &str) {
            self.results.lock().unwrap().push(line.to_string());
        }

        fn note(&self, line: &str) {
            self.notes.lock().unwrap().push(line.to_string());
        }

        fn progress(&self, progress: Progress) {
            self.progress.lock().unwrap().push(progress);
        }
    }
}
