//! What made a record: the source commit, the build, the machine, the instruction set the float
//! kernels used, the job and thread counts and the wall time.
//!
//! The studies write it as `provenance.json` beside their `summary.json` (and the browser study
//! into its export). It is kept out of `summary.json` so that file stays byte-identical for the
//! same configuration on any CPU, instruction set and `--jobs` (what the tests check), while this
//! one says, and by design differs in, how it was made.

use std::path::Path;
use std::process::Command;

use serde::{Deserialize, Serialize};

/// The provenance of one record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The package version of the workspace.
    pub version: String,
    /// `git rev-parse HEAD` of the source tree the program was built from, or `"unknown"` when it
    /// is not a git checkout or git is missing.
    pub commit: String,
    /// Whether that tree had uncommitted changes to tracked files, or new untracked files outside
    /// `.gitignore` (`git status --porcelain`); `None` when unknown.
    pub tree_dirty: Option<bool>,
    /// SHA-256 of the workspace's `Cargo.lock` at build time: every dependency's exact version.
    pub cargo_lock_sha256: String,
    /// `rustc --version` of the compiler that built it.
    pub rustc: String,
    /// Cargo's build profile (`release`, `debug`).
    pub profile: String,
    /// The target triple.
    pub target: String,
    /// The CPU (`model name` of `/proc/cpuinfo`; `"unknown"` elsewhere).
    pub cpu_model: String,
    /// The best instruction set of the float kernels this CPU has ([`kernels::isa::Isa::best_available`]).
    pub cpu_best_isa: String,
    /// The instruction set the float kernels used ([`kernels::isa::active`]; lowered by
    /// `LEGIBLE_ISA`).
    pub isa: String,
    /// Concurrent jobs of the run.
    pub jobs: usize,
    /// `RAYON_NUM_THREADS` (candle's compute threads per job), `"unset"` when it is not set.
    pub compute_threads: String,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
    /// When it finished, seconds since the Unix epoch.
    pub finished_unix_s: u64,
}

/// The fields two records must share to be called the same computation; [`Provenance::differences`]
/// compares them (wall time and finishing time are expected to differ).
pub const COMPARED_FIELDS: [&str; 12] = [
    "version",
    "commit",
    "tree_dirty",
    "cargo_lock_sha256",
    "rustc",
    "profile",
    "target",
    "cpu_model",
    "cpu_best_isa",
    "isa",
    "jobs",
    "compute_threads",
];

impl Provenance {
    /// The provenance of a run in this process that used `jobs` jobs and took `wall_s` seconds.
    pub fn collect(jobs: usize, wall_s: f64) -> Self {
        let source = Path::new(env!("LEGIBLE_SOURCE_DIR"));
        let git = |args: &[&str]| -> Option<String> {
            let out = Command::new("git")
                .arg("-C")
                .arg(source)
                .args(args)
                .output()
                .ok()?;
            out.status
                .success()
                .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        };
        let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
        let tree_dirty = git(&["status", "--porcelain"]).map(|s| !s.is_empty());
        Self {
            version: env!("CARGO_PKG_VERSION").into(),
            commit,
            tree_dirty,
            cargo_lock_sha256: env!("LEGIBLE_BUILD_CARGO_LOCK_SHA256").into(),
            rustc: env!("LEGIBLE_BUILD_RUSTC").into(),
            profile: env!("LEGIBLE_BUILD_PROFILE").into(),
            target: env!("LEGIBLE_BUILD_TARGET").into(),
            cpu_model: cpu_model(),
            cpu_best_isa: kernels::isa::Isa::best_available().name().into(),
            isa: kernels::isa::active().name().into(),
            jobs,
            compute_threads: std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "unset".into()),
            wall_s,
            finished_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        }
    }

    /// The [`COMPARED_FIELDS`] in which `self` and `other` differ, with both values.
    pub fn differences(&self, other: &Provenance) -> Vec<(&'static str, String, String)> {
        let a = serde_json::to_value(self).unwrap_or_default();
        let b = serde_json::to_value(other).unwrap_or_default();
        COMPARED_FIELDS
            .iter()
            .filter_map(|&f| {
                let (x, y) = (&a[f], &b[f]);
                (x != y).then(|| (f, x.to_string(), y.to_string()))
            })
            .collect()
    }

    /// Writes `dir/provenance.json` atomically.
    pub fn write(&self, dir: &Path) -> crate::Result<()> {
        crate::fs::write_json_atomic(&dir.join(FILE_NAME), self)
    }

    /// Reads `dir/provenance.json`: `Ok(None)` when there is none (a record made before
    /// provenance was written), an error naming the file when it is malformed.
    pub fn read(dir: &Path) -> crate::Result<Option<Self>> {
        let file = dir.join(FILE_NAME);
        let bytes = match std::fs::read(&file) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(crate::Error::Io {
                    file,
                    action: "read",
                    source,
                });
            }
        };
        serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|source| crate::Error::Json { file, source })
    }
}

/// The file a study writes beside its `summary.json`.
pub const FILE_NAME: &str = "provenance.json";

/// `model name` of the first processor in `/proc/cpuinfo`, or `"unknown"`.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collect_names_the_build_and_round_trips() {
        let p = Provenance::collect(2, 1.5);
        assert_eq!(p.jobs, 2);
        assert_eq!(p.wall_s, 1.5);
        assert_eq!(p.cargo_lock_sha256.len(), 64, "{}", p.cargo_lock_sha256);
        assert!(p.rustc.starts_with("rustc "), "{}", p.rustc);
        assert!(kernels::isa::Isa::ALL.iter().any(|i| i.name() == p.isa));
        // This crate is tested from its git checkout.
        assert_eq!(p.commit.len(), 40, "{}", p.commit);
        assert!(p.tree_dirty.is_some());
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(Provenance::read(dir.path()).unwrap(), None);
        p.write(dir.path()).unwrap();
        assert_eq!(Provenance::read(dir.path()).unwrap(), Some(p.clone()));
        std::fs::write(dir.path().join(FILE_NAME), b"{\"commit\": 3}").unwrap();
        let e = Provenance::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains("provenance.json"), "{e}");
    }

    #[test]
    fn differences_ignore_the_clock_only() {
        let a = Provenance::collect(1, 10.0);
        let mut b = a.clone();
        b.wall_s = 99.0;
        b.finished_unix_s += 5;
        assert!(a.differences(&b).is_empty());
        b.isa = "scalar-x".into();
        b.jobs = 4;
        let d = a.differences(&b);
        assert_eq!(d.iter().map(|x| x.0).collect::<Vec<_>>(), ["isa", "jobs"]);
    }
}
