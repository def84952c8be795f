//! Sweeps of the GLMM or Busch study: seeds × configurations, on this machine or on Slurm.
//!
//! `cargo run --release --example sweep -- run configs/sweeps/glmm_seeds.toml --backend local --jobs 2`
//! (then `aggregate`, `status`, `wait`, `resubmit`: `-- --help`). The same command line as the
//! `sweep` binary of crates/sweep; the runs re-invoke this executable (`exec`).

fn main() -> std::process::ExitCode {
    legible::sweep::cli::main()
}
