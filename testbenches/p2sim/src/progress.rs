//! The progress bar of long jobs: drawn on stderr when it is a terminal (a run's bar also
//! needs stdout to be one, so a redirected result does not come with a bar), and only once a
//! job has lasted `delay` (short runs draw nothing).

use std::io::IsTerminal;
use std::sync::Arc;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget};
use plant_testbenches::run::Progress;

/// An indicatif bar behind the libraries' [`Progress`] reports.
pub struct Bar {
    bar: ProgressBar,
    started: std::sync::Mutex<Instant>,
    delay: Duration,
    shown: std::sync::atomic::AtomicBool,
}

impl Bar {
    /// A bar for a job, or `None` when nothing is to be drawn (`enabled` false, or stderr
    /// (and stdout, with `need_stdout_terminal`) not a terminal).
    pub fn for_job(
        enabled: bool,
        need_stdout_terminal: bool,
        message: &'static str,
        delay: Duration,
    ) -> Option<Arc<dyn Progress>> {
        let terminal = std::io::stderr().is_terminal()
            && (!need_stdout_terminal || std::io::stdout().is_terminal());
        if !enabled || !terminal {
            return None;
        }
        let bar = ProgressBar::hidden();
        bar.set_message(message);
        Some(Arc::new(Bar {
            bar,
            started: Instant::now().into(),
            delay,
            shown: false.into(),
        }))
    }
}

impl Bar {
    fn show_when_due(&self) {
        use std::sync::atomic::Ordering;
        let due = self
            .started
            .lock()
            .map(|t| t.elapsed() >= self.delay)
            .unwrap_or(true);
        if !self.shown.load(Ordering::Relaxed) && due {
            self.shown.store(true, Ordering::Relaxed);
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
    }
}

impl Progress for Bar {
    fn start(&self, total: u64) {
        // The delay counts from the start of the job's loop, not from the set-up before it.
        if let Ok(mut t) = self.started.lock() {
            *t = Instant::now();
        }
        self.bar.set_length(total);
        self.show_when_due();
    }

    fn set(&self, done: u64) {
        self.show_when_due();
        self.bar.set_position(done);
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
