//! Simulated participants take the watch-and-predict experiment offline, and the experiment's
//! pre-registered analysis runs on their answers: a known answer for the analysis (the
//! Dragan-posterior observer of the study's own β *is* the posterior measure's observer).
//!
//! ```text
//! cargo run --release --example watch_predict_simulate -- --stimuli results/glmm_two_blocks \
//!     [--participants 24] [--observer dragan|dragan_memory|drift_diffusion|learning_only] \
//!     [--beta B] [--design design.json] [--out results/watch_predict_simulated] [--figures]
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use legible::busch_study::{ObserverModel, ObserverParams};
use legible::watch_predict::{
    AnalysisConfig, Design, StimulusSet, analyse, dragan_posterior_observer, simulate_participants,
    write_outputs,
};

#[derive(Parser, Debug)]
struct Args {
    /// A `glmm_two_blocks` (or sweep) output folder.
    #[arg(long)]
    stimuli: PathBuf,
    /// Simulated participants.
    #[arg(long, default_value_t = 24)]
    participants: usize,
    /// The observer: the noiseless Dragan posterior ("dragan"), or busch-study's models.
    #[arg(long, default_value = "dragan")]
    observer: String,
    /// β of the Dragan posterior [default: the study's calibrated β].
    #[arg(long)]
    beta: Option<f64>,
    /// The design (`Design` as JSON) [default: Design::default].
    #[arg(long)]
    design: Option<PathBuf>,
    /// Output folder (summary.json, tables.txt, figures).
    #[arg(long, default_value = "results/watch_predict_simulated")]
    out: PathBuf,
    /// Draw the figures too.
    #[arg(long)]
    figures: bool,
    /// Print nothing.
    #[arg(long)]
    quiet: bool,
}

fn main() -> Result<()> {
    let a = Args::parse();
    let set = StimulusSet::load(&a.stimuli)?;
    let design: Design = match &a.design {
        Some(p) => {
            serde_json::from_slice(&std::fs::read(p).with_context(|| p.display().to_string())?)?
        }
        None => Design::default(),
    };
    let beta = a
        .beta
        .or(set.posterior_beta)
        .context("no --beta and the study records no calibrated β")?;
    let dt = set.stimuli[0].dt;
    let params = match a.observer.as_str() {
        "dragan" => dragan_posterior_observer(beta, dt),
        other => {
            let model = ObserverModel::ALL
                .into_iter()
                .find(|m| m.name() == other)
                .with_context(|| {
                    format!(
                        "--observer {other}: not dragan or {:?}",
                        ObserverModel::ALL.map(|m| m.name())
                    )
                })?;
            ObserverParams {
                model,
                frame_dt: dt,
                beta,
                ..ObserverParams::default()
            }
        }
    };
    if a.participants < 2 {
        bail!(
            "--participants {}: the analysis needs at least 2",
            a.participants
        );
    }
    let answers = simulate_participants(&design, &set, a.participants, &params)?;
    let summary = analyse(&answers, &set, &AnalysisConfig::default())?;
    std::fs::create_dir_all(&a.out)?;
    write_outputs(&a.out, &summary, a.figures)?;
    if !a.quiet {
        println!("{}", summary.tables());
        println!("written to {}", a.out.display());
    }
    Ok(())
}
