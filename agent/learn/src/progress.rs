//! How long work reports its progress, whatever shows it: the command
//! line's progress bars, a Python callback, or nothing.

/// A progress sink. Every method has a default that does nothing.
pub trait Progress: Sync {
    /// A new piece of work of `len` units begins.
    fn start(&self, _what: &str, _len: u64) {}
    /// `pos` units are done.
    fn set_position(&self, _pos: u64) {}
    /// `n` more units are done.
    fn inc(&self, _n: u64) {}
    /// The current figures, e.g. "return −3.2".
    fn message(&self, _msg: String) {}
    /// A line for the user, e.g. "resuming from …".
    fn note(&self, _msg: &str) {}
    /// The piece of work is over.
    fn finish(&self) {}
}

/// Report nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl Progress for Quiet {}
