//! The `sweep` command line (the `sweep` binary and the root package's `sweep` example both call
//! [`main`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand, ValueEnum};

use crate::error::Result;
use crate::local::{LocalOptions, run_local};
use crate::plan::Plan;
use crate::slurm::{self, RunState};
use crate::spec::Sweep;

/// Sweeps: seeds × configurations of the GLMM or Busch study, on this machine or on Slurm.
#[derive(Parser, Debug)]
#[command(name = "sweep", version)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Cmd,
}

/// Where the runs execute.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// A bounded pool of subprocesses on this machine.
    Local,
    /// One Slurm job array.
    Slurm,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Plan the sweep folder and run every unfinished run (local: then aggregate; slurm: submit).
    Run {
        /// The sweep file (TOML, or JSON by extension).
        file: PathBuf,
        /// The sweep folder (default: `results/sweeps/<file stem>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Where the runs execute.
        #[arg(long, value_enum, default_value_t = Backend::Local)]
        backend: Backend,
        /// Local backend: runs at a time.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Local backend: do not aggregate at the end.
        #[arg(long)]
        no_aggregate: bool,
        /// A finished sweep folder whose runs with the same study config (but for the output
        /// folder) are copied instead of run again, their markers naming the origin
        /// (repeatable).
        #[arg(long = "reuse-from", value_name = "SWEEP_DIR")]
        reuse_from: Vec<PathBuf>,
        /// A GLMM sweep folder whose finished runs give their trained models to this sweep's
        /// runs that differ from them only in what the test rollouts roll out (the diffusion
        /// actor's guidance lists and best-of-N): those runs roll out without training again,
        /// each recording where its checkpoints came from in `checkpoints_from.json`
        /// (repeatable).
        #[arg(long = "checkpoints-from", value_name = "SWEEP_DIR")]
        checkpoints_from: Vec<PathBuf>,
    },
    /// Print the runs a sweep file expands to (writes nothing).
    Plan {
        /// The sweep file.
        file: PathBuf,
    },
    /// Run one run in this process (what the backends call).
    Exec {
        /// The sweep folder.
        dir: PathBuf,
        /// The run id.
        #[arg(long, conflicts_with = "index", required_unless_present = "index")]
        run: Option<String>,
        /// The run's manifest index (the Slurm array index).
        #[arg(long)]
        index: Option<usize>,
        /// Concurrent jobs inside the run (GLMM: `--jobs` of glmm_two_blocks; the files do not
        /// depend on it).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
    },
    /// Each run's state (markers; Slurm tasks through squeue/scontrol).
    Status {
        /// The sweep folder.
        dir: PathBuf,
    },
    /// Wait until no Slurm task of the sweep is queued or running.
    Wait {
        /// The sweep folder.
        dir: PathBuf,
        /// Give up after this many seconds.
        #[arg(long, default_value_t = 86_400)]
        timeout: u64,
        /// Seconds between polls.
        #[arg(long, default_value_t = 5.0)]
        poll: f64,
    },
    /// Submit the failed Slurm tasks again (only them).
    Resubmit {
        /// The sweep folder.
        dir: PathBuf,
    },
    /// Write sweep_summary.json, tables.txt, tables.md and the figures.
    Aggregate {
        /// The sweep folder.
        dir: PathBuf,
    },
    /// Write `failure_anatomy.json` (how each failed rollout failed, from its replay) into every
    /// finished GLMM run of the sweep folder; needs the runs' rollouts and replays (before export).
    Failures {
        /// The sweep folder.
        dir: PathBuf,
    },
    /// Copy the records of the finished runs (runs.json; per run its config, marker, summary.json,
    /// tables.txt, timings.json; no checkpoints, demos or rollouts) into DEST: small enough to
    /// keep in git, enough for `aggregate` and for `run --reuse-from DEST` on another machine.
    Export {
        /// The sweep folder.
        dir: PathBuf,
        /// Where the records go (created; a folder exported from another sweep is refused).
        dest: PathBuf,
    },
    /// Regenerate every generated block (`<!-- generated: NAME ARGS -->` … `<!-- /generated -->`)
    /// of README.md and docs/*.md from the committed records; with --check write nothing and
    /// fail, naming the file and block, when a doc differs from what the records give.
    Docs {
        /// Compare only; exit 1 when a block differs.
        #[arg(long)]
        check: bool,
        /// The folder that holds README.md and docs/ (the paths in the blocks are relative to it).
        #[arg(long, default_value = ".")]
        root: PathBuf,
    },
}

fn default_out(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    PathBuf::from("results/sweeps").join(stem)
}

fn exe() -> Result<PathBuf> {
    std::env::current_exe().map_err(crate::error::io("sweep", "find the running executable"))
}

fn print_status(st: &[slurm::RunStatus]) -> usize {
    let mut not_done = 0;
    for s in st {
        let state = match &s.state {
            RunState::Done => "done".to_string(),
            RunState::NotSubmitted => "not submitted".to_string(),
            RunState::Active(a) => a.to_lowercase(),
            RunState::Failed(why) => format!("FAILED: {why}"),
        };
        if s.state != RunState::Done {
            not_done += 1;
        }
        println!(
            "{:>4}  {:<12} {}  {state}",
            s.index,
            s.task.as_deref().unwrap_or("-"),
            s.id
        );
    }
    not_done
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Cmd::Plan { file } => {
            let sweep = Sweep::load(&file)?;
            for (run, _) in sweep.expand(&default_out(&file))? {
                println!("{:>4}  {}", run.index, run.id);
            }
        }
        Cmd::Run {
            file,
            out,
            backend,
            jobs,
            quiet,
            no_aggregate,
            reuse_from,
            checkpoints_from,
        } => {
            let sweep = Sweep::load(&file)?;
            let dir = out.unwrap_or_else(|| default_out(&file));
            let plan = Plan::create(&sweep, &dir)?;
            for other in &reuse_from {
                let taken = plan.adopt_from(&Plan::open(other)?)?;
                println!(
                    "reused {} finished runs from {}",
                    taken.len(),
                    other.display()
                );
                for a in &taken {
                    println!("  {} <- {}", a.id, a.from.display());
                }
            }
            for other in &checkpoints_from {
                let taken = plan.take_checkpoints_from(&Plan::open(other)?)?;
                println!(
                    "{} runs took their trained models from {}",
                    taken.len(),
                    other.display()
                );
                for t in &taken {
                    println!("  {} <- {}", t.id, t.from.display());
                }
            }
            let pending = plan.pending().len();
            println!(
                "sweep {}: {} runs, {} already done, {} to run",
                plan.dir.display(),
                plan.runs().len(),
                plan.runs().len() - pending,
                pending
            );
            match backend {
                Backend::Local => {
                    let report = run_local(
                        &plan,
                        &LocalOptions {
                            jobs,
                            quiet,
                            exe: exe()?,
                        },
                    )?;
                    println!(
                        "ran {} runs, skipped {} finished ones",
                        report.started.len(),
                        report.skipped
                    );
                    if !no_aggregate {
                        let w = crate::aggregate::aggregate(&plan)?;
                        for f in &w.files {
                            println!("wrote {}", f.display());
                        }
                    }
                }
                Backend::Slurm => {
                    let script = slurm::write_script(&plan, &sweep.spec.slurm, &exe()?)?;
                    println!("wrote {}", script.display());
                    match slurm::submit_pending(&plan, false)? {
                        Some((job, idx)) => {
                            println!("submitted job {job}, array {}", slurm::array_spec(&idx))
                        }
                        None => println!("nothing to submit"),
                    }
                }
            }
        }
        Cmd::Exec {
            dir,
            run,
            index,
            jobs,
        } => {
            let plan = Plan::open(&dir)?;
            let sel = run.unwrap_or_else(|| index.unwrap_or_default().to_string());
            let run = match index {
                Some(i) => plan.runs().get(i).ok_or_else(|| crate::Error::NoSuchRun {
                    dir: plan.dir.clone(),
                    run: i.to_string(),
                    n: plan.runs().len(),
                })?,
                None => plan.find(&sel)?,
            }
            .clone();
            match crate::exec::exec(&plan, &run, jobs)? {
                crate::exec::Outcome::AlreadyDone => println!("{}: already done", run.id),
                crate::exec::Outcome::Finished => println!("{}: done", run.id),
            }
        }
        Cmd::Status { dir } => {
            let plan = Plan::open(&dir)?;
            let n = print_status(&slurm::status(&plan)?);
            println!("{n} of {} runs not done", plan.runs().len());
        }
        Cmd::Wait { dir, timeout, poll } => {
            let plan = Plan::open(&dir)?;
            let st = slurm::wait(
                &plan,
                Duration::from_secs(timeout),
                Duration::from_secs_f64(poll.max(0.05)),
            )?;
            let n = print_status(&st);
            if n > 0 {
                println!(
                    "{n} of {} runs not done (resubmit the failed ones with `sweep resubmit`)",
                    plan.runs().len()
                );
                return Ok(ExitCode::from(2));
            }
        }
        Cmd::Resubmit { dir } => {
            let plan = Plan::open(&dir)?;
            match slurm::submit_pending(&plan, true)? {
                Some((job, idx)) => {
                    println!("resubmitted job {job}, array {}", slurm::array_spec(&idx))
                }
                None => println!("no failed runs"),
            }
        }
        Cmd::Aggregate { dir } => {
            let plan = Plan::open(&dir)?;
            let w = crate::aggregate::aggregate(&plan)?;
            for f in &w.files {
                println!("wrote {}", f.display());
            }
        }
        Cmd::Failures { dir } => {
            let plan = Plan::open(&dir)?;
            for f in crate::failures::write_failure_anatomies(&plan)? {
                println!("wrote {}", f.display());
            }
        }
        Cmd::Docs { check, root } => {
            let outcomes = crate::docs::run_docs(&root, check)?;
            let differ: Vec<_> = outcomes.iter().filter(|o| o.differs).collect();
            for o in &differ {
                let verb = if check {
                    "differs from what the records give"
                } else {
                    "regenerated"
                };
                println!("{}:{}: block `{}` {verb}", o.file.display(), o.line, o.spec);
                if check && let Some((old, new)) = &o.first_difference {
                    println!("    committed: {old}");
                    println!("    records:   {new}");
                }
            }
            println!(
                "{} generated blocks in {} docs, {} {}",
                outcomes.len(),
                outcomes
                    .iter()
                    .map(|o| &o.file)
                    .collect::<std::collections::BTreeSet<_>>()
                    .len(),
                differ.len(),
                match (check, differ.is_empty()) {
                    (true, true) => "differ: the docs are what the records give",
                    (true, false) => "differ (regenerate them with `sweep docs`)",
                    (false, _) => "rewritten",
                }
            );
            if check && !differ.is_empty() {
                return Ok(ExitCode::FAILURE);
            }
        }
        Cmd::Export { dir, dest } => {
            let plan = Plan::open(&dir)?;
            let n = plan.export_records(&dest)?;
            println!(
                "exported the records of {n} of {} runs to {}",
                plan.runs().len(),
                dest.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Parse the process's arguments and run; errors are printed with their causes.
pub fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                eprintln!("  caused by: {s}");
                src = s.source();
            }
            ExitCode::FAILURE
        }
    }
}
