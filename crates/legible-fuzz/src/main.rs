//! The long fuzz pass: `cargo run --release -p legible-fuzz -- --target all --iterations 100000
//! --seed S` (see the crate README).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use legible_fuzz::runner::{self, Options};

#[global_allocator]
static ALLOC: legible_fuzz::alloc::CappedAlloc = legible_fuzz::alloc::CappedAlloc;

/// Fuzz the workspace's file parsers (stable toolchain, seeded, reproducible).
#[derive(Parser, Debug)]
struct Args {
    /// Target name, or `all`.
    #[arg(long, default_value = "all")]
    target: String,
    /// Inputs per target.
    #[arg(long, default_value_t = 100_000)]
    iterations: u64,
    /// Master seed (same seed and build ⇒ same inputs).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Wall-time budget per target in seconds (stops early; 0 = none).
    #[arg(long, default_value_t = 0)]
    seconds: u64,
    /// Per-input time limit in milliseconds.
    #[arg(long, default_value_t = 2000)]
    time_limit_ms: u64,
    /// Do not shrink new findings.
    #[arg(long)]
    no_shrink: bool,
    /// Where findings are saved (default: the crate's findings/).
    #[arg(long)]
    findings: Option<PathBuf>,
    /// Regenerate the seed corpus (crates/legible-fuzz/corpus) and exit.
    #[arg(long)]
    make_corpus: bool,
    /// Replay one file through `--target` (a finding's reproducer) and exit.
    #[arg(long)]
    replay: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("legible-fuzz: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: Args) -> legible_fuzz::Result<ExitCode> {
    if args.make_corpus {
        for p in legible_fuzz::corpus::make(&runner::corpus_dir())? {
            println!("{}", p.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let limit = Duration::from_millis(args.time_limit_ms);
    if let Some(file) = &args.replay {
        // The target is the findings folder's name unless given.
        let name = if args.target == "all" {
            file.parent()
                .and_then(|p| p.file_name())
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        } else {
            args.target.clone()
        };
        let target = legible_fuzz::targets_named(&name)?.remove(0);
        return Ok(match runner::replay(target, file, limit)? {
            Ok(o) => {
                println!("{name}: {}: {o:?}", file.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                println!("{name}: {}: {e}", file.display());
                ExitCode::from(1)
            }
        });
    }
    let opts = Options {
        seed: args.seed,
        iterations: args.iterations,
        budget: (args.seconds > 0).then(|| Duration::from_secs(args.seconds)),
        time_limit: limit,
        findings: args.findings.unwrap_or_else(runner::findings_dir),
        corpus: runner::corpus_dir(),
        progress: true,
        shrink: !args.no_shrink,
    };
    let mut reports = Vec::new();
    for t in legible_fuzz::targets_named(&args.target)? {
        eprintln!("{}: fuzzing ({})", t.name(), t.owner());
        let r = runner::run_target(t, &opts)?;
        let hang = r.stopped_by_hang;
        reports.push(r);
        if hang {
            break;
        }
    }
    println!(
        "\n{:<20} {:<12} {:>9} {:>9} {:>9} {:>8} {:>7} {:>6} {:>9}",
        "target",
        "owner",
        "inputs",
        "accepted",
        "rejected",
        "inputs/s",
        "panics",
        "new",
        "peak MiB"
    );
    let mut new = 0;
    for r in &reports {
        let n = r.new_findings().count();
        new += n;
        println!(
            "{:<20} {:<12} {:>9} {:>9} {:>9} {:>8.0} {:>7} {:>6} {:>9}",
            r.target,
            r.owner,
            r.inputs,
            r.accepted,
            r.rejected,
            r.inputs as f64 / r.elapsed.as_secs_f64().max(1e-9),
            r.findings.len(),
            n,
            r.peak_bytes >> 20
        );
    }
    for r in &reports {
        for f in &r.findings {
            println!(
                "  {} {:?}{}: {} ({} hits)\n      at {}\n      via {}\n      input {} from {}; saved {}",
                r.target,
                f.kind,
                if f.known { " (known)" } else { "" },
                f.message,
                f.hits,
                f.location,
                f.workspace_frame.as_deref().unwrap_or("-"),
                f.index,
                f.seed_name,
                f.saved.display()
            );
        }
    }
    let hang = reports.iter().any(|r| r.stopped_by_hang);
    if hang {
        // The stuck worker thread would keep the process alive.
        std::process::exit(1);
    }
    Ok(if new > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
