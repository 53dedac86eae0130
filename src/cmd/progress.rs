//! Progress bars: drawn on standard error when it is a terminal, hidden when
//! it is piped or redirected. The libraries report progress through
//! callbacks or traits; this module is the only place that draws.

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar of `len` steps with the indicatif `template`, or a hidden bar when
/// standard error is not a terminal.
pub fn bar(len: u64, template: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    b.set_style(ProgressStyle::with_template(template).expect("the templates are constants"));
    b.enable_steady_tick(Duration::from_millis(200));
    b
}

/// A [`ProgressBar`] as the progress sink of `ipsf reproduce`.
pub struct Reproduce(pub ProgressBar);

impl ipsf::experiments::Progress for Reproduce {
    fn announce(&self, steps: u64) {
        self.0.inc_length(steps);
    }
    fn tick(&self) {
        self.0.inc(1);
    }
    fn status(&self, message: &str) {
        self.0.set_message(message.to_string());
    }
}
