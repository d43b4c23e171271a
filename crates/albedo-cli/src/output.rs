//! Printing: errors, warnings and progress to stderr, results to stdout.

use albedo::pipeline::{Level, Log, Message, Observer};
use std::sync::Mutex;
use std::time::Instant;

/// Loops over more items than this get a progress bar.
const PROGRESS_POINTS: usize = 1_000_000;

pub fn print_error(e: &anyhow::Error) {
    let mut msg = format!("error: {e}");
    for cause in e.chain().skip(1) {
        // A cause whose text the message already holds (an I/O error named
        // with its file) is not said twice.
        let cause = cause.to_string();
        if !msg.ends_with(&cause) {
            msg += &format!(": {cause}");
        }
    }
    eprintln!("{msg}");
}

pub fn warn(msg: &str) {
    eprintln!("warning: {msg}");
}

/// Shows a job's messages and progress on stderr: a progress bar for long
/// loops, a spinner while a large file is read, the demo's numbered steps
/// with the time since the start (bars are hidden when stderr is not a
/// terminal).
pub struct Terminal {
    bar: Mutex<Option<indicatif::ProgressBar>>,
    start: Instant,
    steps: Mutex<usize>,
}

impl Terminal {
    pub fn new() -> Self {
        Terminal {
            bar: Mutex::new(None),
            start: Instant::now(),
            steps: Mutex::new(0),
        }
    }
}

fn new_bar(what: &str, total: usize) -> indicatif::ProgressBar {
    if total == 0 {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_message(what.to_string());
        bar.enable_steady_tick(std::time::Duration::from_millis(120));
        return bar;
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what} {{bar:40}} {{pos}}/{{len}} points ({{per_sec}}, {{eta}})"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

impl Observer for Terminal {
    fn message(&self, m: &Message) {
        match m.level {
            Level::Warning => warn(&m.text),
            Level::Note => eprintln!("note: {}", m.text),
            Level::Info => eprintln!("{}", m.text),
        }
    }

    fn begin(&self, what: &str, total: usize) {
        if total == 0 || total > PROGRESS_POINTS {
            if let Ok(mut b) = self.bar.lock() {
                *b = Some(new_bar(what, total));
            }
        }
    }

    fn advance(&self, done: usize) {
        if let Ok(b) = self.bar.lock() {
            if let Some(b) = b.as_ref() {
                b.inc(done as u64);
            }
        }
    }

    fn end(&self) {
        if let Ok(mut b) = self.bar.lock() {
            if let Some(b) = b.take() {
                b.finish_and_clear();
            }
        }
    }

    fn step(&self, what: &str) {
        if let Ok(mut n) = self.steps.lock() {
            *n += 1;
            eprintln!(
                "[{:>5.1} s] {}. {what}",
                self.start.elapsed().as_secs_f64(),
                *n
            );
        }
    }
}

/// Runs a pipeline job with its messages and progress shown on stderr.
pub fn with_terminal<T>(job: impl FnOnce(&mut Log) -> albedo::Result<T>) -> anyhow::Result<T> {
    let terminal = Terminal::new();
    let mut log = Log::new(&terminal);
    Ok(job(&mut log)?)
}

/// Writes results to stdout; a closed pipe (`albedo info x | head`) is not an error.
pub fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// Prints a report as pretty JSON (keys in alphabetical order) on stdout.
pub fn print_json(report: &impl serde::Serialize) -> anyhow::Result<()> {
    let value = serde_json::to_value(report)?;
    print_stdout(&(serde_json::to_string_pretty(&value)? + "\n"))
}
