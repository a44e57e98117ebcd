//! Progress for long runs: a bar with plant-steps done and ETA on a terminal, plain lines
//! (every ~10 %) otherwise, nothing with `--quiet`. The library reports progress through a
//! callback; only the CLI decides how to show it.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};

pub struct Bar {
    bar: Option<ProgressBar>,
    plain: bool,
    last_decile: AtomicU64,
    label: String,
}

impl Bar {
    pub fn new(quiet: bool, label: &str) -> Bar {
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let b = ProgressBar::with_draw_target(Some(1), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template(
                    "{msg} [{bar:40}] {human_pos}/{human_len} plant-steps  {per_sec}  ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b.set_message(label.to_string());
            b
        });
        Bar {
            bar,
            plain: !quiet && !tty,
            last_decile: AtomicU64::new(0),
            label: label.to_string(),
        }
    }

    /// `done` of `total` plant-steps.
    pub fn update(&self, done: u64, total: u64) {
        if let Some(b) = &self.bar {
            b.set_length(total.max(1));
            b.set_position(done.min(total));
        } else if self.plain && total > 0 {
            let dec = done * 10 / total;
            if self.last_decile.fetch_max(dec, Ordering::Relaxed) < dec {
                eprintln!(
                    "{}: {}% ({done} of {total} plant-steps)",
                    self.label,
                    dec * 10
                );
            }
        }
    }

    /// A message line that does not break the bar.
    pub fn println(&self, m: &str) {
        match &self.bar {
            Some(b) => b.println(m),
            None => eprintln!("{m}"),
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
