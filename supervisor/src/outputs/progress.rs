//! A progress bar for runs longer than a few seconds: on stderr, only when stderr is a terminal and the
//! caller asked for it, so scripts, `--json` and CI logs stay clean.

use std::io::IsTerminal;

/// A bar that may be hidden.
pub struct Progress(Option<indicatif::ProgressBar>);

/// A bar over `total` ticks, shown if `show` and stderr is a terminal.
pub fn bar(show: bool, total: u64, what: &str) -> Progress {
    if !show || !std::io::stderr().is_terminal() {
        return Progress(None);
    }
    let b = indicatif::ProgressBar::new(total);
    let style = indicatif::ProgressStyle::with_template(
        "{prefix} [{bar:40}] {percent:>3}% {pos}/{len} ticks, {elapsed} (eta {eta})",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
    .progress_chars("=> ");
    b.set_style(style);
    b.set_prefix(what.to_string());
    Progress(Some(b))
}

impl Progress {
    pub fn set(&self, pos: u64) {
        if let Some(b) = &self.0 {
            b.set_position(pos);
        }
    }
    pub fn done(&self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}
