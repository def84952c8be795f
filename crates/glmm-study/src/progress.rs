//! Progress of the study's training runs on the terminal: a [`glmm_models::FitObserver`] drawing
//! a [`study_kit::progress::bar`] (the library reports, the study draws).

use glmm_models::{EpochRecord, FitObserver};
use indicatif::ProgressBar;

/// A progress bar over a model's gradient steps, with the latest epoch's losses as its message.
#[derive(Debug)]
pub struct TrainingBar {
    bar: ProgressBar,
    quiet: bool,
}

impl TrainingBar {
    /// A bar that appears when training starts; `quiet` hides it.
    pub fn new(quiet: bool) -> Self {
        Self {
            bar: ProgressBar::hidden(),
            quiet,
        }
    }
}

impl FitObserver for TrainingBar {
    fn on_start(&mut self, kind: &str, total_steps: u64) {
        self.bar = study_kit::progress::bar(total_steps, kind, self.quiet);
    }

    fn on_step(&mut self, _step: u64) {
        self.bar.inc(1);
    }

    fn on_epoch(&mut self, rec: &EpochRecord) {
        let losses: Vec<String> = rec
            .losses
            .iter()
            .map(|(k, v)| format!("{k} {v:.4}"))
            .collect();
        self.bar
            .set_message(format!("epoch {} {}", rec.epoch, losses.join(" ")));
    }

    fn on_finish(&mut self) {
        self.bar.finish_and_clear();
    }
}
