//! What a figure function gets: where to write, how large to run, and where
//! to report progress. The progress sink is a trait so that this crate holds
//! no user-interface type; the binary draws a bar, tests pass [`NoProgress`].

use std::path::{Path, PathBuf};

use crate::setup::Settings;

/// Receives the progress of a run. Every method has a no-op default.
///
/// The total number of steps is not known in advance: each figure announces
/// its steps when it starts, then ticks one per finished step.
pub trait Progress: Sync {
    /// `steps` more steps of work are coming.
    fn announce(&self, steps: u64) {
        let _ = steps;
    }
    /// One step finished.
    fn tick(&self) {}
    /// The figure now running.
    fn status(&self, message: &str) {
        let _ = message;
    }
}

/// A [`Progress`] that shows nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoProgress;

impl Progress for NoProgress {}

/// A figure's view of the run.
pub struct Ctx<'a> {
    out: &'a Path,
    /// The run's settings.
    pub settings: Settings,
    progress: &'a dyn Progress,
}

impl<'a> Ctx<'a> {
    /// A context writing into `out`.
    pub fn new(out: &'a Path, settings: Settings, progress: &'a dyn Progress) -> Self {
        Ctx {
            out,
            settings,
            progress,
        }
    }

    /// The path of output file `name` in the output folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.out.join(name)
    }

    /// One step of work finished.
    pub fn tick(&self) {
        self.progress.tick();
    }

    /// `n` more steps of work are coming (a figure announces its work when it
    /// knows it).
    pub fn announce(&self, n: u64) {
        self.progress.announce(n);
    }

    /// Shows which figure is running.
    pub fn status(&self, msg: &str) {
        self.progress.status(msg);
    }
}
