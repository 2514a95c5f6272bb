//! Progress of the stages of a bake on stderr: bars on a terminal, plain lines otherwise.

use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pnd_bake::Progress;

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Nothing (`--quiet`).
    Off,
    /// One bar per stage (stderr is a terminal).
    Bars,
    /// A line `STAGE: P% (T s)` at every tenth of a stage and at least every 10 s (stderr is a
    /// log or a pipe).
    Lines,
}

/// The current stage of [`Mode::Lines`].
#[derive(Debug)]
struct Stage {
    name: String,
    total: u64,
    done: u64,
    tenth: u64,
    start: Instant,
    last: Instant,
}

/// Progress of a bake in the chosen [`Mode`].
#[derive(Debug)]
pub struct Bars {
    mode: Mode,
    bar: Mutex<Option<ProgressBar>>,
    stage: Mutex<Option<Stage>>,
}

impl Bars {
    pub fn new(mode: Mode) -> Self {
        Bars { mode, bar: Mutex::new(None), stage: Mutex::new(None) }
    }
}

impl Progress for Bars {
    fn start(&self, name: &str, total: u64) {
        match self.mode {
            Mode::Off => {}
            Mode::Bars => {
                let style = ProgressStyle::with_template("{msg:>18} [{bar:40}] {pos}/{len} {elapsed}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> ");
                let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
                    .with_style(style)
                    .with_message(name.to_string());
                if let Ok(mut b) = self.bar.lock() {
                    *b = Some(bar);
                }
            }
            Mode::Lines => {
                let now = Instant::now();
                if let Ok(mut s) = self.stage.lock() {
                    *s = Some(Stage { name: name.to_string(), total: total.max(1), done: 0, tenth: 0, start: now, last: now });
                }
            }
        }
    }

    fn advance(&self, n: u64) {
        match self.mode {
            Mode::Off => {}
            Mode::Bars => {
                if let Ok(b) = self.bar.lock()
                    && let Some(b) = b.as_ref()
                {
                    b.inc(n);
                }
            }
            Mode::Lines => {
                if let Ok(mut s) = self.stage.lock()
                    && let Some(s) = s.as_mut()
                {
                    s.done = (s.done + n).min(s.total);
                    let tenth = s.done * 10 / s.total;
                    if s.done < s.total && (tenth > s.tenth || s.last.elapsed().as_secs_f64() >= 10.0) {
                        s.tenth = s.tenth.max(tenth);
                        s.last = Instant::now();
                        eprintln!("{}: {}% ({:.1} s)", s.name, s.done * 100 / s.total, s.start.elapsed().as_secs_f64());
                    }
                }
            }
        }
    }

    fn finish(&self) {
        match self.mode {
            Mode::Off => {}
            Mode::Bars => {
                if let Ok(mut b) = self.bar.lock()
                    && let Some(b) = b.take()
                {
                    b.finish();
                }
            }
            Mode::Lines => {
                if let Ok(mut s) = self.stage.lock()
                    && let Some(s) = s.take()
                {
                    eprintln!("{}: done ({:.1} s)", s.name, s.start.elapsed().as_secs_f64());
                }
            }
        }
    }
}
