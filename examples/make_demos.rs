//! Generates the GLMM stand-in demonstrations (§5.1: 280 multimodal two-block picks) with the
//! scripted demonstrator, writes them in robomimic's HDF5 layout, prints the Eq. 8 histogram and
//! draws GLMM Fig. 2b/2c (all demos; the top 10 % by Eq. 8), top and side views, SVG and PNG.
//!
//! ```text
//! cargo run --release --example make_demos -- --n 280 --seed 0 --out demos.hdf5 [--figures DIR | --no-figures] [--quiet]
//! ```
//!
//! The figures go next to the output file unless `--figures DIR` says otherwise:
//! `fig2b_all_demos.{svg,png}` and `fig2c_top10_eq8.{svg,png}`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use demonstrator::{
    DemonstratorConfig, eq8_by_mode, eq8_scores, histogram, make_demos_report, plot_demo_paths,
    to_dataset, top_fraction,
};
use glmm_sim::TwoBlockConfig;
use indicatif::{ProgressBar, ProgressStyle};

const USAGE: &str = "usage: make_demos [--n N] [--seed S] [--out FILE.hdf5] [--figures DIR | --no-figures] [--quiet]";

fn main() -> Result<()> {
    let (mut n, mut seed, mut out, mut figures, mut quiet) =
        (280usize, 0u64, PathBuf::from("demos.hdf5"), None, false);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = |name: &str| {
            args.next()
                .with_context(|| format!("{name} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--n" => n = val("--n")?.parse().context("--n")?,
            "--seed" => seed = val("--seed")?.parse().context("--seed")?,
            "--out" => out = PathBuf::from(val("--out")?),
            "--figures" => figures = Some(Some(PathBuf::from(val("--figures")?))),
            "--no-figures" => figures = Some(None),
            "--quiet" => quiet = true,
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(());
            }
            other => bail!("unknown argument {other:?}\n{USAGE}"),
        }
    }
    let (sim, cfg) = (TwoBlockConfig::default(), DemonstratorConfig::default());
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(n as u64)
    };
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} demos [{elapsed}<{eta}]",
    )?);
    let t0 = Instant::now();
    let report = make_demos_report(&sim, &cfg, n, seed, |k| bar.set_position(k as u64))?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "{n} successful demos in {secs:.2} s: {} attempts, {} failed and retried ({:.1} %)",
        report.attempts,
        report.failures.len(),
        100.0 * report.failure_rate()
    );
    for f in &report.failures {
        println!(
            "  demo {} ({}): {}",
            f.demo_index,
            f.plan.mode.as_str(),
            f.reason
        );
    }

    let scores = eq8_scores(&report.demos)?;
    let all: Vec<usize> = (0..report.demos.len()).collect();
    let top = top_fraction(&scores, 0.1);
    for (name, idx) in [("all demos", &all), ("top 10 %", &top)] {
        println!("Eq. 8 legibility (raw) by approach mode, {name}:");
        for (mode, m) in eq8_by_mode(&report.demos, &scores, idx) {
            let (n, mean, lo, hi) = (m.n, m.mean, m.min, m.max);
            println!("  {mode:<10} n = {n:3}  mean {mean:.3}  range [{lo:.3}, {hi:.3}]");
        }
    }
    println!("Eq. 8 histogram (all demos):");
    for (lo, hi, count) in histogram(&scores, 12) {
        println!("  [{lo:.3}, {hi:.3})  {count:4}  {}", "#".repeat(count));
    }

    let beside_out = out.parent().map(PathBuf::from).unwrap_or_default();
    if let Some(dir) = figures.unwrap_or(Some(beside_out)) {
        let dir = if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir
        };
        std::fs::create_dir_all(&dir).with_context(|| format!("create {}", dir.display()))?;
        let b = plot_demo_paths(
            &sim,
            &report.demos,
            &all,
            &dir.join("fig2b_all_demos"),
            "GLMM Fig. 2b: all demonstrations",
        )?;
        let c = plot_demo_paths(
            &sim,
            &report.demos,
            &top,
            &dir.join("fig2c_top10_eq8"),
            "GLMM Fig. 2c: top 10 % by Eq. 8",
        )?;
        println!(
            "figures: {}",
            b.iter()
                .chain(&c)
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }

    let dataset = to_dataset(report.demos, &sim, &cfg, seed)?;
    dataset.write_atomic(&out)?;
    println!(
        "wrote {} ({} demos, {} samples)",
        out.display(),
        dataset.demos.len(),
        dataset.total()
    );
    Ok(())
}
