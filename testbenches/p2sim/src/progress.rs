//! The progress of long jobs on stderr, in one of two forms:
//!
//! - [`Bar`]: a bar drawn when stderr is a terminal (a run's bar also needs stdout to be one,
//!   so a redirected result does not come with a bar), and only once a job has lasted `delay`
//!   (short runs draw nothing). It shows the current stage's name, position and ETA.
//! - [`Lines`] (`--progress`): one line when a stage starts and one when it ends, and a total
//!   line at the end of the job, for logs and CI where a bar is not drawn.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use plant_testbenches::run::Progress;

/// The bar's line: the stage (or job) name, the bar, the position and the stage's ETA.
const BAR_TEMPLATE: &str = "{msg} [{wide_bar}] {pos}/{len}, ETA {eta}";

/// An indicatif bar behind the libraries' [`Progress`] reports.
pub struct Bar {
    bar: ProgressBar,
    /// When the job's first stage started (`None` before it).
    started: Mutex<Option<Instant>>,
    delay: Duration,
    shown: AtomicBool,
}

impl Bar {
    /// A bar for a job, or `None` when nothing is to be drawn (`enabled` false, or stderr
    /// (and stdout, with `need_stdout_terminal`) not a terminal). `message` names the job on
    /// the bar until a stage names itself.
    pub fn for_job(
        enabled: bool,
        need_stdout_terminal: bool,
        message: &'static str,
        delay: Duration,
    ) -> Option<Arc<dyn Progress>> {
        Self::for_job_with(enabled, false, need_stdout_terminal, message, "", delay)
    }

    /// The progress of job `job` counted in `unit`s (`simulations`): with `lines` (the user's
    /// `--progress`) a [`Lines`] printer on stderr whether or not it is a terminal; else a
    /// bar as [`Bar::for_job`] makes it (when `enabled_bar` and the terminals allow), or
    /// `None`.
    pub fn for_job_with(
        enabled_bar: bool,
        lines: bool,
        need_stdout_terminal: bool,
        job: &'static str,
        unit: &'static str,
        delay: Duration,
    ) -> Option<Arc<dyn Progress>> {
        if lines {
            return Some(Arc::new(Lines::new(job, unit, Box::new(std::io::stderr()))));
        }
        let terminal = std::io::stderr().is_terminal()
            && (!need_stdout_terminal || std::io::stdout().is_terminal());
        if !enabled_bar || !terminal {
            return None;
        }
        let bar = Bar::hidden(job, delay);
        Some(Arc::new(bar))
    }

    /// A bar that draws nothing until the job has lasted `delay`.
    fn hidden(message: &'static str, delay: Duration) -> Bar {
        let bar = ProgressBar::hidden();
        if let Ok(style) = ProgressStyle::with_template(BAR_TEMPLATE) {
            bar.set_style(style);
        }
        bar.set_message(message);
        Bar {
            bar,
            started: Mutex::new(None),
            delay,
            shown: AtomicBool::new(false),
        }
    }

    fn show_when_due(&self) {
        let due = self
            .started
            .lock()
            .map(|t| t.is_some_and(|t| t.elapsed() >= self.delay))
            .unwrap_or(true);
        if !self.shown.load(Ordering::Relaxed) && due {
            self.shown.store(true, Ordering::Relaxed);
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
    }

    /// A stage (named or not) begins: the position, elapsed time and ETA start again.
    fn begin(&self, name: Option<&str>, total: u64) {
        // The delay counts from the start of the job's loop (its first stage), not from the
        // set-up before it, and not again at each stage.
        if let Ok(mut t) = self.started.lock() {
            t.get_or_insert_with(Instant::now);
        }
        self.bar.reset();
        if let Some(n) = name {
            self.bar.set_message(n.to_string());
        }
        self.bar.set_length(total);
        self.show_when_due();
    }
}

impl Progress for Bar {
    fn start(&self, total: u64) {
        self.begin(None, total);
    }

    fn stage(&self, name: &str, total: u64) {
        self.begin(Some(name), total);
    }

    fn set(&self, done: u64) {
        self.show_when_due();
        self.bar.set_position(done);
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// The time since a fixed instant (the printer's creation); tests give a manual clock.
type Clock = Box<dyn Fn() -> Duration + Send + Sync>;

/// One line per stage of a job on a writer (stderr for `--progress`):
///
/// ```text
/// diagnose: screening (11 simulations)...
/// diagnose: screening done, 11 simulations in 3.2 s
/// diagnose: second cause (6 simulations)...
/// diagnose: second cause done, 6 simulations in 1.9 s
/// diagnose: done, 17 simulations in 5.1 s
/// ```
///
/// A stage without a name ([`Progress::start`]) prints `diagnose: 11 simulations...` and no
/// line of its own at its end (the total line says it). A stage that ends short of its total
/// says `stopped, 7 of 11 simulations`, and so does the total line.
pub struct Lines {
    job: &'static str,
    unit: &'static str,
    clock: Clock,
    state: Mutex<LinesState>,
}

struct LinesState {
    out: Box<dyn Write + Send>,
    /// The running stage.
    stage: Option<Stage>,
    /// When the job's first stage started; `None` between jobs.
    job_start: Option<Duration>,
    /// Units done in the job's ended stages.
    job_done: u64,
    /// Whether an ended stage fell short of its total.
    stopped: bool,
}

struct Stage {
    name: Option<String>,
    total: u64,
    done: u64,
    start: Duration,
}

impl Lines {
    /// A printer of job `job`'s stages, counted in `unit`s, onto `out`.
    pub fn new(job: &'static str, unit: &'static str, out: Box<dyn Write + Send>) -> Lines {
        let origin = Instant::now();
        Lines::with_clock(job, unit, out, Box::new(move || origin.elapsed()))
    }

    /// As [`Lines::new`] with the time taken from `clock`.
    fn with_clock(
        job: &'static str,
        unit: &'static str,
        out: Box<dyn Write + Send>,
        clock: Clock,
    ) -> Lines {
        Lines {
            job,
            unit,
            clock,
            state: Mutex::new(LinesState {
                out,
                stage: None,
                job_start: None,
                job_done: 0,
                stopped: false,
            }),
        }
    }

    fn begin(&self, name: Option<&str>, total: u64) {
        let now = (self.clock)();
        let Ok(mut st) = self.state.lock() else {
            return;
        };
        self.end_stage(&mut st, now);
        st.job_start.get_or_insert(now);
        let job = self.job;
        let line = match name {
            Some(n) => format!("{job}: {n} ({})...", self.count(total)),
            None => format!("{job}: {}...", self.count(total)),
        };
        write_line(&mut st.out, &line);
        st.stage = Some(Stage {
            name: name.map(str::to_string),
            total,
            done: 0,
            start: now,
        });
    }

    /// `n` units: `11 simulations`, `1 simulation` (the unit is given in the plural).
    fn count(&self, n: u64) -> String {
        let unit = match self.unit.strip_suffix('s') {
            Some(one) if n == 1 => one,
            _ => self.unit,
        };
        format!("{n} {unit}")
    }

    /// Ends the running stage, with its line when it has a name.
    fn end_stage(&self, st: &mut LinesState, now: Duration) {
        let Some(s) = st.stage.take() else {
            return;
        };
        st.job_done += s.done;
        let short = s.done < s.total;
        st.stopped |= short;
        if let Some(name) = &s.name {
            let job = self.job;
            let time = seconds(now.saturating_sub(s.start));
            let line = if short {
                format!(
                    "{job}: {name} stopped, {} of {} in {time}",
                    s.done,
                    self.count(s.total)
                )
            } else {
                format!("{job}: {name} done, {} in {time}", self.count(s.done))
            };
            write_line(&mut st.out, &line);
        }
    }
}

impl Progress for Lines {
    fn start(&self, total: u64) {
        self.begin(None, total);
    }

    fn stage(&self, name: &str, total: u64) {
        self.begin(Some(name), total);
    }

    fn set(&self, done: u64) {
        // Reports come from the job's threads and may arrive out of order: the largest counts.
        if let Ok(mut st) = self.state.lock() {
            if let Some(s) = st.stage.as_mut() {
                s.done = s.done.max(done);
            }
        }
    }

    fn finish(&self) {
        let now = (self.clock)();
        let Ok(mut st) = self.state.lock() else {
            return;
        };
        self.end_stage(&mut st, now);
        // A job without a stage printed nothing and ends without a line; a second `finish`
        // ends nothing.
        let Some(start) = st.job_start.take() else {
            return;
        };
        let how = if st.stopped { "stopped" } else { "done" };
        let line = format!(
            "{}: {how}, {} in {}",
            self.job,
            self.count(st.job_done),
            seconds(now.saturating_sub(start))
        );
        write_line(&mut st.out, &line);
        st.job_done = 0;
        st.stopped = false;
    }
}

/// Runs `job` as the one stage `name` (of one unit) of `progress`: the progress of a job whose
/// library reports none of its own. A failed job ends the stage short ("stopped").
pub fn one_stage<T, E>(
    progress: Option<&Arc<dyn Progress>>,
    name: &str,
    job: impl FnOnce() -> Result<T, E>,
) -> Result<T, E> {
    if let Some(p) = progress {
        p.stage(name, 1);
    }
    let r = job();
    if let Some(p) = progress {
        if r.is_ok() {
            p.set(1);
        }
        p.finish();
    }
    r
}

/// Writes `line` and a newline in one write (lines of other output do not interleave), and
/// ignores a closed stderr: progress is no result.
fn write_line(out: &mut Box<dyn Write + Send>, line: &str) {
    let _ = out.write_all(format!("{line}\n").as_bytes());
    let _ = out.flush();
}

/// A duration as `3.2 s`, or `2 min 05 s` from a minute on.
fn seconds(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 59.95 {
        format!("{s:.1} s")
    } else {
        let whole = s.round() as u64;
        format!("{} min {:02} s", whole / 60, whole % 60)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    /// A writer into a shared buffer, read back by the test.
    #[derive(Clone, Default)]
    struct Sink(Arc<Mutex<Vec<u8>>>);

    impl Write for Sink {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Sink {
        fn text(&self) -> String {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
        }
    }

    /// A printer on a sink with a clock the test advances (milliseconds).
    fn printer() -> (Lines, Sink, Arc<AtomicU64>) {
        let sink = Sink::default();
        let ms = Arc::new(AtomicU64::new(0));
        let m = ms.clone();
        let lines = Lines::with_clock(
            "diagnose",
            "simulations",
            Box::new(sink.clone()),
            Box::new(move || Duration::from_millis(m.load(Ordering::Relaxed))),
        );
        (lines, sink, ms)
    }

    #[test]
    fn lines_print_each_stage_and_the_total() {
        let (p, sink, ms) = printer();
        ms.store(500, Ordering::Relaxed);
        p.stage("screening", 11);
        for k in 1..=11 {
            p.set(k);
        }
        ms.store(3_700, Ordering::Relaxed);
        p.stage("second cause", 6);
        // Out of order from two threads: the largest count stands.
        p.set(6);
        p.set(5);
        ms.store(5_600, Ordering::Relaxed);
        p.finish();
        assert_eq!(
            sink.text(),
            "diagnose: screening (11 simulations)...\n\
             diagnose: screening done, 11 simulations in 3.2 s\n\
             diagnose: second cause (6 simulations)...\n\
             diagnose: second cause done, 6 simulations in 1.9 s\n\
             diagnose: done, 17 simulations in 5.1 s\n"
        );
        // A second finish ends nothing.
        p.finish();
        assert_eq!(sink.text().lines().count(), 5);
    }

    #[test]
    fn lines_of_an_unnamed_or_stopped_job() {
        let (p, sink, ms) = printer();
        p.start(4);
        p.set(4);
        ms.store(61_400, Ordering::Relaxed);
        p.finish();
        assert_eq!(
            sink.text(),
            "diagnose: 4 simulations...\ndiagnose: done, 4 simulations in 1 min 01 s\n"
        );

        let (p, sink, ms) = printer();
        p.stage("screening", 11);
        p.set(7);
        ms.store(2_000, Ordering::Relaxed);
        p.finish();
        assert_eq!(
            sink.text(),
            "diagnose: screening (11 simulations)...\n\
             diagnose: screening stopped, 7 of 11 simulations in 2.0 s\n\
             diagnose: stopped, 7 simulations in 2.0 s\n"
        );

        // No stage, no line.
        let (p, sink, _) = printer();
        p.set(3);
        p.finish();
        assert_eq!(sink.text(), "");
    }

    #[test]
    fn one_stage_reports_a_whole_job() {
        let (p, sink, ms) = printer();
        let p: Arc<dyn Progress> = Arc::new(p);
        let r: Result<u8, ()> = one_stage(Some(&p), "fitting", || {
            ms.store(1_200, Ordering::Relaxed);
            Ok(3)
        });
        assert_eq!(r, Ok(3));
        let _ = one_stage::<(), _>(Some(&p), "fitting", || Err("bad"));
        assert_eq!(
            sink.text(),
            "diagnose: fitting (1 simulation)...\n\
             diagnose: fitting done, 1 simulation in 1.2 s\n\
             diagnose: done, 1 simulation in 1.2 s\n\
             diagnose: fitting (1 simulation)...\n\
             diagnose: fitting stopped, 0 of 1 simulation in 0.0 s\n\
             diagnose: stopped, 0 simulations in 0.0 s\n"
        );
    }

    #[test]
    fn the_default_stage_is_a_start() {
        // A `Progress` that only knows `start` sees each stage as one.
        #[derive(Default)]
        struct Starts(Mutex<Vec<u64>>);
        impl Progress for Starts {
            fn start(&self, total: u64) {
                self.0.lock().unwrap().push(total);
            }
            fn set(&self, _: u64) {}
            fn finish(&self) {}
        }
        let s = Starts::default();
        s.stage("screening", 11);
        s.stage("second cause", 6);
        assert_eq!(*s.0.lock().unwrap(), vec![11, 6]);
    }

    #[test]
    fn a_stage_resets_the_bar() {
        let b = Bar::hidden("diagnose", Duration::from_secs(3600));
        assert_eq!(b.bar.message(), "diagnose");
        b.start(20);
        b.set(20);
        assert_eq!(
            b.bar.message(),
            "diagnose",
            "an unnamed stage keeps the name"
        );
        b.stage("screening", 11);
        assert_eq!(b.bar.position(), 0);
        assert_eq!(b.bar.length(), Some(11));
        assert_eq!(b.bar.message(), "screening");
        b.set(9);
        assert_eq!(b.bar.position(), 9);
        b.stage("second cause", 6);
        assert_eq!(b.bar.position(), 0);
        assert_eq!(b.bar.length(), Some(6));
        assert_eq!(b.bar.message(), "second cause");
        // The delay counts from the first stage: an hour has not passed, nothing is drawn.
        assert!(!b.shown.load(Ordering::Relaxed));
        b.finish();
    }

    #[test]
    fn the_delay_counts_from_the_first_stage() {
        let b = Bar::hidden("run", Duration::ZERO);
        assert!(!b.shown.load(Ordering::Relaxed));
        b.set(0);
        assert!(
            !b.shown.load(Ordering::Relaxed),
            "not before the job starts"
        );
        b.stage("screening", 2);
        assert!(b.shown.load(Ordering::Relaxed));
        b.finish();
    }
}
