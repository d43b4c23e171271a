//! What a job says while it runs: messages for the user, progress over long
//! loops, and the numbered steps of a long job. The caller decides how to
//! show them (the CLI prints to stderr with progress bars; Python keeps
//! them); the job keeps its messages for its report as well.

use serde::Serialize;

/// How much a message matters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// What was done (`wrote calibration.toml and its plots`).
    Info,
    /// Something the user may want to know (`64 rings recovered from the point order`).
    Note,
    /// Something that makes the result weaker or partial.
    Warning,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Message {
    pub level: Level,
    pub text: String,
}

/// Receives what a job says as it runs. Every method has a default that
/// does nothing, so an observer implements only what it shows.
pub trait Observer: Sync {
    fn message(&self, _message: &Message) {}
    /// A loop over `total` items begins; `what` names it (`normals`, `k_d`).
    fn begin(&self, _what: &str, _total: usize) {}
    /// `done` more items of the current loop are finished.
    fn advance(&self, _done: usize) {}
    /// The current loop is over.
    fn end(&self) {}
    /// A numbered step of a long job begins (the demo's stages).
    fn step(&self, _what: &str) {}
}

/// An observer that shows nothing.
pub struct Quiet;

impl Observer for Quiet {}

/// A job's messages: each goes to the observer when it is said and is kept
/// for the job's report.
pub struct Log<'a> {
    observer: &'a dyn Observer,
    messages: Vec<Message>,
}

impl<'a> Log<'a> {
    pub fn new(observer: &'a dyn Observer) -> Self {
        Log {
            observer,
            messages: Vec::new(),
        }
    }

    fn say(&mut self, level: Level, text: String) {
        let m = Message { level, text };
        self.observer.message(&m);
        self.messages.push(m);
    }

    pub fn info(&mut self, text: impl Into<String>) {
        self.say(Level::Info, text.into());
    }

    pub fn note(&mut self, text: impl Into<String>) {
        self.say(Level::Note, text.into());
    }

    pub fn warn(&mut self, text: impl Into<String>) {
        self.say(Level::Warning, text.into());
    }

    pub fn step(&self, what: &str) {
        self.observer.step(what);
    }

    /// Runs `body` with a progress callback for a loop over `total` items.
    pub fn with_progress<T>(
        &self,
        what: &str,
        total: usize,
        body: impl FnOnce(&(dyn Fn(usize) + Sync)) -> T,
    ) -> T {
        let observer = self.observer;
        observer.begin(what, total);
        let value = body(&|done| observer.advance(done));
        observer.end();
        value
    }

    /// The messages said so far, in order.
    pub fn messages(&self) -> &[Message] {
        &self.messages
    }

    pub fn into_messages(self) -> Vec<Message> {
        self.messages
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[derive(Default)]
    struct Recorder(Mutex<Vec<String>>);

    impl Observer for Recorder {
        fn message(&self, m: &Message) {
            if let Ok(mut v) = self.0.lock() {
                v.push(format!("{:?}: {}", m.level, m.text));
            }
        }
        fn begin(&self, what: &str, total: usize) {
            if let Ok(mut v) = self.0.lock() {
                v.push(format!("begin {what} {total}"));
            }
        }
        fn advance(&self, done: usize) {
            if let Ok(mut v) = self.0.lock() {
                v.push(format!("advance {done}"));
            }
        }
        fn end(&self) {
            if let Ok(mut v) = self.0.lock() {
                v.push("end".into());
            }
        }
    }

    #[test]
    fn messages_reach_the_observer_in_order_and_stay_in_the_log() {
        let r = Recorder::default();
        let mut log = Log::new(&r);
        log.note("a");
        let x = log.with_progress("k_d", 10, |p| {
            p(4);
            p(6);
            7
        });
        log.warn("b");
        assert_eq!(x, 7);
        assert_eq!(
            *r.0.lock().unwrap(),
            [
                "Note: a",
                "begin k_d 10",
                "advance 4",
                "advance 6",
                "end",
                "Warning: b"
            ]
        );
        let m = log.into_messages();
        assert_eq!(m.len(), 2);
        assert_eq!(m[1].level, Level::Warning);
    }
}
