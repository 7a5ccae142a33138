//! A progress bar on stderr for long work, drawn only when stderr is a terminal.

use std::io::IsTerminal;

/// A progress counter in bytes of input; a no-op when hidden.
#[derive(Clone, Debug, Default)]
pub struct Progress(Option<indicatif::ProgressBar>);

impl Progress {
    /// No progress display.
    pub fn hidden() -> Self {
        Progress(None)
    }

    /// A bar over `total_bytes`, shown only when stderr is a terminal and not `quiet`.
    pub fn bytes(total_bytes: u64, label: &str, quiet: bool) -> Self {
        if quiet || !std::io::stderr().is_terminal() {
            return Progress(None);
        }
        let bar = indicatif::ProgressBar::new(total_bytes);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_message(label.to_string());
        Progress(Some(bar))
    }

    /// Records `bytes` more of input done.
    pub fn advance(&self, bytes: u64) {
        if let Some(bar) = &self.0 {
            bar.inc(bytes);
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.0 {
            bar.finish_and_clear();
        }
    }
}
