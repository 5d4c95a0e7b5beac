//! Progress bars (indicatif) for the learning crate's long work.

use indicatif::{ProgressBar, ProgressStyle};
use std::sync::Mutex;

/// A progress bar per piece of work, on stderr.
#[derive(Default)]
pub struct Bars {
    bar: Mutex<Option<ProgressBar>>,
}

fn with(b: &Mutex<Option<ProgressBar>>, f: impl FnOnce(&ProgressBar)) {
    if let Ok(guard) = b.lock() {
        if let Some(pb) = guard.as_ref() {
            f(pb);
        }
    }
}

impl halo_learn::Progress for Bars {
    fn start(&self, what: &str, len: u64) {
        let pb = ProgressBar::new(len);
        pb.set_style(
            ProgressStyle::with_template(&format!(
                "{what} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} ({{per_sec}}, eta {{eta}}) {{msg}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        if let Ok(mut b) = self.bar.lock() {
            *b = Some(pb);
        }
    }
    fn set_position(&self, pos: u64) {
        with(&self.bar, |pb| pb.set_position(pos));
    }
    fn inc(&self, n: u64) {
        with(&self.bar, |pb| pb.inc(n));
    }
    fn message(&self, msg: String) {
        with(&self.bar, |pb| pb.set_message(msg));
    }
    fn note(&self, msg: &str) {
        eprintln!("{msg}");
    }
    fn finish(&self) {
        with(&self.bar, |pb| pb.finish());
    }
}
