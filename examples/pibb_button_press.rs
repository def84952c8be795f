//! Busch et al.'s button-press study with simulated observers: Experiments A–D.
//!
//! ```text
//! cargo run --release --example pibb_button_press -- [--experiments A,B,C,D] [--subjects 9]
//!     [--seed 2016] [--out results/pibb_button_press] [--threads 0] [--quiet] [--no-figures]
//! ```
//!
//! `--subjects` sets the number of observers in A and in B (C keeps 4 per policy, D 16).

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use legible::busch_study::{Experiment, StudyConfig, run_study};

/// Busch et al.'s button-press study (PI^BB, DMP and viapoint policies, simulated observers).
#[derive(Parser, Debug)]
struct Args {
    /// Experiments to run, comma-separated (C and D also run A and B).
    #[arg(long, value_delimiter = ',', default_value = "A,B,C,D")]
    experiments: Vec<Experiment>,
    /// Observers in A and in B.
    #[arg(long, default_value_t = StudyConfig::default().observers_ab)]
    subjects: usize,
    /// Master seed.
    #[arg(long, default_value_t = StudyConfig::default().seed)]
    seed: u64,
    /// Output directory (summary.json, trials.json, config.json, tables.txt, figures).
    #[arg(long, default_value = "results/pibb_button_press")]
    out: PathBuf,
    /// Worker threads (0: all available cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Do not write the figures.
    #[arg(long)]
    no_figures: bool,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let cfg = StudyConfig {
        seed: args.seed,
        experiments: args.experiments,
        observers_ab: args.subjects,
        out: Some(args.out.clone()),
        threads: args.threads,
        figures: !args.no_figures,
        quiet: args.quiet,
        ..StudyConfig::default()
    };
    let summary = run_study(&cfg)?;
    print!("{}", summary.tables());
    println!("results written to {}", args.out.display());
    Ok(())
}
