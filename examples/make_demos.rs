//! Generates the GLMM stand-in demonstrations (§5.1: 280 multimodal two-block picks) with the
//! scripted demonstrator, writes them in robomimic's HDF5 layout, prints the Eq. 8 report
//! (`legible::demonstrator::DemoReport`) and draws GLMM Fig. 2b/2c (all demos; the top 10 % by Eq. 8).
//!
//! ```text
//! cargo run --release --example make_demos -- --n 280 --seed 0 --out demos.hdf5 [--figures DIR | --no-figures] [--quiet]
//! ```

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use legible::demonstrator::{
    DemoReport, DemonstratorConfig, make_demos_report, plot_fig2, to_dataset,
};
use legible::glmm_sim::TwoBlockConfig;

/// Generate the scripted two-block demonstrations (robomimic HDF5) and GLMM Fig. 2b/2c.
#[derive(Parser, Debug)]
struct Args {
    /// Number of successful demos.
    #[arg(long, default_value_t = 280)]
    n: usize,
    /// Seed of the demo set.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file (robomimic HDF5 layout).
    #[arg(long, default_value = "demos.hdf5")]
    out: PathBuf,
    /// Directory for fig2b_all_demos.{svg,png} and fig2c_top10_eq8.{svg,png} [default: beside --out].
    #[arg(long, conflicts_with = "no_figures")]
    figures: Option<PathBuf>,
    /// Draw no figures.
    #[arg(long)]
    no_figures: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let (sim, cfg) = (TwoBlockConfig::default(), DemonstratorConfig::default());
    let bar = legible::study_kit::progress::bar(args.n as u64, "demos", args.quiet);
    let t0 = Instant::now();
    let report = make_demos_report(&sim, &cfg, args.n, args.seed, |k| {
        bar.set_position(k as u64)
    })?;
    bar.finish_and_clear();
    print!("{}", report.text(t0.elapsed().as_secs_f64()));
    let analysis = DemoReport::new(&report.demos)?;
    print!("{}", analysis.text());
    if !args.no_figures {
        let beside_out = || args.out.parent().map(PathBuf::from).unwrap_or_default();
        let dir = args.figures.clone().unwrap_or_else(beside_out);
        let written = plot_fig2(&sim, &report.demos, &analysis.top, &dir)?;
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        println!("figures: {}", names.join(", "));
    }
    let dataset = to_dataset(report.demos, &sim, &cfg, args.seed)?;
    dataset.write_atomic(&args.out)?;
    let (n, total) = (dataset.demos.len(), dataset.total());
    println!("wrote {} ({n} demos, {total} samples)", args.out.display());
    Ok(())
}
