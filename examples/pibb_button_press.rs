//! Busch et al.'s button-press study with simulated observers: Experiments A–D.
//!
//! ```text
//! cargo run --release --example pibb_button_press -- [--experiments A,B,C,D] [--subjects 9]
//!     [--seed 2016] [--out results/pibb_button_press] [--quiet] [--no-figures]
//! ```
//!
//! `--subjects` sets the number of observers in A and in B (C keeps 4 per policy, D 16).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use busch_study::{Experiment, StudyConfig, run_study};

fn main() -> Result<()> {
    let mut cfg = StudyConfig::default();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().with_context(|| format!("{name} needs a value"));
        match arg.as_str() {
            "--experiments" => {
                cfg.experiments = value("--experiments")?
                    .split(',')
                    .map(|s| s.parse::<Experiment>())
                    .collect::<busch_study::Result<_>>()?;
            }
            "--subjects" => {
                cfg.observers_ab = value("--subjects")?.parse().context("--subjects")?
            }
            "--seed" => cfg.seed = value("--seed")?.parse().context("--seed")?,
            "--out" => cfg.out = Some(PathBuf::from(value("--out")?)),
            "--threads" => cfg.threads = value("--threads")?.parse().context("--threads")?,
            "--quiet" => cfg.quiet = true,
            "--no-figures" => cfg.figures = false,
            "-h" | "--help" => {
                println!(
                    "usage: pibb_button_press [--experiments A,B,C,D] [--subjects N] [--seed S] \
                     [--out DIR] [--threads N] [--quiet] [--no-figures]"
                );
                return Ok(());
            }
            other => bail!("unknown argument `{other}` (try --help)"),
        }
    }
    let summary = run_study(&cfg)?;
    print!("{}", summary.tables());
    if let Some(out) = &cfg.out {
        println!("results written to {}", out.display());
    }
    Ok(())
}
