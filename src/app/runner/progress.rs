//! The progress line of a run on stderr, and the interrupt (SIGINT/SIGTERM) that stops it at the end of a batch.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::sim::{SimError, Totals};

/// Seconds between the plain progress lines when stderr is not a terminal (logs, Slurm task output).
pub(crate) const PLAIN_PROGRESS_INTERVAL_S: f64 = 10.0;
/// Resolution of the progress bar (positions per run).
pub(crate) const PROGRESS_BAR_LEN: u64 = 1000;

/// The progress of a run on stderr: an indicatif bar on a terminal, plain lines every
/// [`PLAIN_PROGRESS_INTERVAL_S`] otherwise, or nothing (`--quiet`).
pub(crate) enum ProgressLine {
    Off,
    Bar(indicatif::ProgressBar),
    Plain { last: Option<Instant> },
}

impl ProgressLine {
    pub(crate) fn new(on: bool) -> Self {
        use std::io::IsTerminal;
        if !on {
            return Self::Off;
        }
        if !std::io::stderr().is_terminal() {
            return Self::Plain { last: None };
        }
        let bar = indicatif::ProgressBar::new(PROGRESS_BAR_LEN);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:30.cyan/blue} {percent:>3}%  {msg}")
        {
            bar.set_style(style);
        }
        Self::Bar(bar)
    }

    /// `frac`: the run's simulated-time fraction done.
    pub(crate) fn update(&mut self, frac: f64, msg: String) {
        match self {
            Self::Off => {}
            Self::Bar(b) => {
                b.set_position((frac * PROGRESS_BAR_LEN as f64) as u64);
                b.set_message(msg);
            }
            Self::Plain { last } => {
                if last.is_none_or(|l| l.elapsed().as_secs_f64() >= PLAIN_PROGRESS_INTERVAL_S) {
                    eprintln!("  {msg}");
                    *last = Some(Instant::now());
                }
            }
        }
    }

    /// A line above the bar (warnings).
    pub(crate) fn println(&self, line: &str) {
        match self {
            Self::Bar(b) => b.println(line),
            _ => eprintln!("{line}"),
        }
    }

    pub(crate) fn finish(&self) {
        if let Self::Bar(b) = self {
            b.finish_and_clear();
        }
    }
}

/// Set by the SIGINT/SIGTERM handler ([`install_interrupt_handler`]): the run loop then stops at the end of its
/// batch, writes a checkpoint and the outputs, and returns [`SimError::Interrupted`].
pub(crate) static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Routes SIGINT and SIGTERM to the run loop (see [`INTERRUPTED`]) instead of killing the process at once. Call
/// once, before [`run_scene`] or [`resume_run`].
pub fn install_interrupt_handler() -> Result<(), String> {
    ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst))
        .map_err(|e| format!("installing the SIGINT/SIGTERM handler: {e}"))
}

/// Stops the running loop as SIGINT would (tests and embedders).
pub fn request_interrupt() {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Whether an interrupt was asked for; a new run clears it.
pub(crate) fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// The error of a run interrupted at the totals `t`, its outputs in `out`.
pub(crate) fn interrupt_error(t: &Totals, out: &Path) -> SimError {
    SimError::Interrupted {
        step: t.step,
        time: t.time,
        dir: out.display().to_string(),
    }
}
