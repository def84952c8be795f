//! The sweep folder: the manifest (`runs.json`, index → id), each run's config
//! (`runs/<id>/sweep_run.json`), its completion marker (`runs/<id>/sweep_done.json`) and locks.
//!
//! ```text
//! <sweep dir>/runs.json                 study + every run (index, id, config id, overrides, seed)
//! <sweep dir>/runs/<id>/sweep_run.json  the run's full study config (its out = this folder)
//! <sweep dir>/runs/<id>/sweep_done.json written atomically after the study returned Ok
//! <sweep dir>/runs/<id>/sweep_exec.log  the local backend's log of the run (stdout + stderr)
//! <sweep dir>/runs/<id>/…               the study's own output (summary.json, checkpoints/, …)
//! <sweep dir>/slurm/                    the job-array script, submissions, task logs
//! <sweep dir>/sweep_summary.json, tables.txt, tables.md, sweep_*.{svg,png}   (aggregate)
//! ```

use std::fs::File;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result, io};
use crate::spec::{Run, StudyKind, Sweep};

/// `runs.json`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Manifest {
    /// The study.
    pub study: StudyKind,
    /// Every run; `runs[i].index == i` (the Slurm array index).
    pub runs: Vec<Run>,
}

/// `runs/<id>/sweep_run.json`: what `sweep exec` runs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct RunFile {
    /// The run.
    pub run: Run,
    /// Its full study config as JSON.
    pub config: Value,
}

/// `runs/<id>/sweep_done.json`: the completion marker.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DoneMarker {
    /// The run id.
    pub id: String,
    /// The seed.
    pub seed: u64,
    /// Set when the run was not executed here: its files were copied from this finished run of
    /// another sweep, whose config was the same ([`Plan::adopt_from`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reused_from: Option<PathBuf>,
}

/// A run [`Plan::adopt_from`] took from another sweep.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Adopted {
    /// The run of this sweep.
    pub id: String,
    /// The finished run folder its files came from.
    pub from: PathBuf,
}

/// A run whose trained models [`Plan::take_checkpoints_from`] copied from another sweep's run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Taken {
    /// The run of this sweep.
    pub id: String,
    /// The finished run folder its checkpoints came from.
    pub from: PathBuf,
}

/// The top-level config fields that say where and how loudly a study writes, not what it
/// computes (GLMM: `out_dir`, Busch: `out`; both: `quiet`): they differ between two sweeps'
/// copies of one run.
const OUTPUT_FIELDS: [&str; 3] = ["out_dir", "out", "quiet"];

/// The sweep's own files in a run folder, never copied between sweeps.
const SWEEP_FILES: [&str; 4] = [
    "sweep_run.json",
    "sweep_done.json",
    "sweep.lock",
    "sweep_exec.log",
];

/// The study files of a finished run that [`Plan::export_records`] keeps: what `aggregate`
/// reads (`summary.json`, and `provenance.json`: commit, build, CPU, instruction set, jobs), and
/// the run's own tables and phase timings, where its checkpoints came from, and its failure
/// anatomy (`aggregate` reads it too). Each is copied when the run has it (runs made before
/// provenance was written have none).
pub const RECORD_FILES: [&str; 6] = [
    "summary.json",
    "provenance.json",
    "tables.txt",
    "timings.json",
    glmm_study::CHECKPOINTS_FROM_FILE,
    glmm_study::failure_anatomy::FILE_NAME,
];

fn what_it_computes(config: &Value) -> Value {
    let mut v = config.clone();
    if let Value::Object(m) = &mut v {
        for k in OUTPUT_FIELDS {
            m.remove(k);
        }
    }
    v
}

fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).map_err(io(to, "create folder"))?;
    for e in std::fs::read_dir(from).map_err(io(from, "read folder"))? {
        let e = e.map_err(io(from, "read folder"))?;
        let name = e.file_name();
        if SWEEP_FILES.iter().any(|f| name == *f) {
            continue;
        }
        let (src, dst) = (e.path(), to.join(&name));
        let kind = e.file_type().map_err(io(&src, "stat"))?;
        if kind.is_dir() {
            copy_tree(&src, &dst)?;
        } else if kind.is_file() {
            std::fs::copy(&src, &dst).map_err(io(&src, "copy"))?;
        }
    }
    Ok(())
}

/// A planned sweep folder.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The sweep folder (absolute).
    pub dir: PathBuf,
    /// The manifest.
    pub manifest: Manifest,
}

fn read_json<T: serde::de::DeserializeOwned>(file: &Path) -> Result<T> {
    let bytes = std::fs::read(file).map_err(io(file, "read"))?;
    serde_json::from_slice(&bytes).map_err(|source| Error::Json {
        file: file.to_path_buf(),
        source,
    })
}

impl Plan {
    /// Expand `sweep` into `dir` (created if needed): write the manifest and every run's config,
    /// atomically. A folder already planned from the same sweep is reused as it is (that is how a
    /// sweep resumes); one planned from a different sweep is refused (`PlanMismatch`).
    pub fn create(sweep: &Sweep, dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(io(dir, "create folder"))?;
        let dir = std::fs::canonicalize(dir).map_err(io(dir, "resolve"))?;
        let expanded = sweep.expand(&dir)?;
        let manifest = Manifest {
            study: sweep.spec.study,
            runs: expanded.iter().map(|(r, _)| r.clone()).collect(),
        };
        let plan = Self { dir, manifest };
        let mpath = plan.dir.join("runs.json");
        if mpath.exists() {
            let old: Manifest = read_json(&mpath)?;
            if old.study != plan.manifest.study {
                return Err(plan.mismatch("the study"));
            }
            if old.runs != plan.manifest.runs {
                return Err(plan.mismatch("the list of runs"));
            }
        }
        for (run, cfg) in &expanded {
            let file = RunFile {
                run: run.clone(),
                config: cfg.to_value(),
            };
            let path = plan.run_dir(run).join("sweep_run.json");
            if path.exists() {
                let old: RunFile = read_json(&path)?;
                if old != file {
                    return Err(plan.mismatch(&format!("the config of run {}", run.id)));
                }
            } else {
                study_kit::fs::write_json_atomic(&path, &file)?;
            }
        }
        if !mpath.exists() {
            study_kit::fs::write_json_atomic(&mpath, &plan.manifest)?;
        }
        Ok(plan)
    }

    fn mismatch(&self, what: &str) -> Error {
        Error::PlanMismatch {
            dir: self.dir.clone(),
            what: what.to_string(),
        }
    }

    /// Open a planned sweep folder.
    pub fn open(dir: &Path) -> Result<Self> {
        let dir = std::fs::canonicalize(dir).map_err(io(dir, "open sweep folder"))?;
        let manifest: Manifest = read_json(&dir.join("runs.json"))?;
        for (i, r) in manifest.runs.iter().enumerate() {
            if r.index != i {
                return Err(Error::BadSummary {
                    file: dir.join("runs.json"),
                    reason: format!("run {} has index {}, expected {i}", r.id, r.index),
                });
            }
        }
        Ok(Self { dir, manifest })
    }

    /// The runs.
    pub fn runs(&self) -> &[Run] {
        &self.manifest.runs
    }

    /// `runs/<id>/`.
    pub fn run_dir(&self, run: &Run) -> PathBuf {
        self.dir.join("runs").join(&run.id)
    }

    /// The completion marker of `run`.
    pub fn marker(&self, run: &Run) -> PathBuf {
        self.run_dir(run).join("sweep_done.json")
    }

    /// Whether `run` finished (its completion marker exists).
    pub fn is_done(&self, run: &Run) -> bool {
        self.marker(run).is_file()
    }

    /// The runs without a completion marker.
    pub fn pending(&self) -> Vec<&Run> {
        self.runs().iter().filter(|r| !self.is_done(r)).collect()
    }

    /// The run with this id, or with this index when `sel` is a number that is no id.
    pub fn find(&self, sel: &str) -> Result<&Run> {
        self.runs()
            .iter()
            .find(|r| r.id == sel)
            .or_else(|| sel.parse::<usize>().ok().and_then(|i| self.runs().get(i)))
            .ok_or_else(|| Error::NoSuchRun {
                dir: self.dir.clone(),
                run: sel.to_string(),
                n: self.runs().len(),
            })
    }

    /// Take finished runs from `other` instead of running them again: every unfinished run of
    /// this plan whose study config equals that of a finished run of `other` (the same study,
    /// every field but the output folder and `quiet`, seed included) gets a copy of that run's
    /// files (not the sweep's own `sweep_*` files) and a completion marker naming where they came
    /// from (`reused_from`). The studies are deterministic (same config and seed ⇒ the same
    /// `summary.json`, bit for bit), so the copy is what running it would write; the marker is
    /// written last, so an interrupted copy leaves the run unfinished. Returns what was taken.
    ///
    /// # Errors
    /// `PlanMismatch` when `other` is a sweep of another study; I/O errors naming the file.
    pub fn adopt_from(&self, other: &Plan) -> Result<Vec<Adopted>> {
        if other.manifest.study != self.manifest.study {
            return Err(Error::PlanMismatch {
                dir: other.dir.clone(),
                what: format!(
                    "the study ({:?}, this sweep's is {:?}): nothing can be reused",
                    other.manifest.study, self.manifest.study
                ),
            });
        }
        // (what it computes, its folder, where its files were first computed)
        let mut done: Vec<(Value, PathBuf, PathBuf)> = Vec::new();
        for r in other.runs() {
            if other.is_done(r) {
                let marker: DoneMarker = read_json(&other.marker(r))?;
                // a reused run names its origin, so provenance never chains through copies
                let origin = marker.reused_from.unwrap_or_else(|| other.run_dir(r));
                let config = what_it_computes(&other.run_file(r)?.config);
                done.push((config, other.run_dir(r), origin));
            }
        }
        let mut adopted = Vec::new();
        for r in self.pending() {
            let mine = what_it_computes(&self.run_file(r)?.config);
            let Some((_, src, origin)) = done.iter().find(|(c, _, _)| *c == mine) else {
                continue;
            };
            let _lock = Lock::try_take(&self.run_dir(r).join("sweep.lock"))?;
            copy_tree(src, &self.run_dir(r))?;
            study_kit::fs::write_json_atomic(
                &self.marker(r),
                &DoneMarker {
                    id: r.id.clone(),
                    seed: r.seed,
                    reused_from: Some(origin.clone()),
                },
            )?;
            adopted.push(Adopted {
                id: r.id.clone(),
                from: origin.clone(),
            });
        }
        Ok(adopted)
    }

    /// For each unfinished GLMM run of this sweep whose folder has no fingerprint yet, the
    /// finished run of `other` whose configuration differs from it only in what the test
    /// rollouts roll out (`glmm_study::ROLLOUT_ONLY`) gives it its checkpoints
    /// (`glmm_study::CheckpointSource::copy_into`, recorded in the run folder's
    /// `checkpoints_from.json`); the run then rolls out without training again. Runs with no
    /// such source are left to train. Returns the runs that took checkpoints.
    ///
    /// A run locked by another process (running) is left alone; a run of `other` without
    /// `summary.json` is no source.
    ///
    /// # Errors
    /// `PlanMismatch` when either sweep is not a GLMM one; a run file that is not a GLMM
    /// config; a finished run of `other` that cannot be a source (no fingerprint, another
    /// format version, no checkpoints); the copy's I/O errors.
    pub fn take_checkpoints_from(&self, other: &Plan) -> Result<Vec<Taken>> {
        for p in [self, other] {
            if p.manifest.study != StudyKind::Glmm {
                return Err(Error::PlanMismatch {
                    dir: p.dir.clone(),
                    what: format!(
                        "the study ({:?}): only GLMM runs have checkpoints to take",
                        p.manifest.study
                    ),
                });
            }
        }
        // The other sweep's finished runs: a run without `summary.json` (unfinished, or left out
        // of an exported folder) is no source; a finished run that cannot be one (no
        // fingerprint, another format version, no checkpoints) is an error naming it.
        let mut sources = Vec::new();
        for r in other.runs() {
            let dir = other.run_dir(r);
            if !dir.join("summary.json").exists() {
                continue;
            }
            let source =
                glmm_study::CheckpointSource::open(&dir).map_err(|source| Error::Glmm {
                    run: r.id.clone(),
                    source: Box::new(source),
                })?;
            sources.push(source);
        }
        let mut taken = Vec::new();
        for r in self.pending() {
            let dir = self.run_dir(r);
            if dir.join(glmm_study::FINGERPRINT_FILE).exists() {
                continue;
            }
            let file = dir.join("sweep_run.json");
            let cfg: glmm_study::StudyConfig = serde_json::from_value(self.run_file(r)?.config)
                .map_err(|source| Error::Json { file, source })?;
            let glmm = |source| Error::Glmm {
                run: r.id.clone(),
                source: Box::new(source),
            };
            let mut found = None;
            for s in &sources {
                if s.blocking(&cfg).map_err(glmm)?.is_empty() {
                    found = Some(s);
                    break;
                }
            }
            let Some(source) = found else { continue };
            // A run another process is executing has its own models coming: leave it.
            let _lock = match Lock::try_take(&dir.join("sweep.lock")) {
                Ok(lock) => lock,
                Err(Error::Busy { .. }) => continue,
                Err(e) => return Err(e),
            };
            if source.copy_into(&cfg).map_err(glmm)?.is_some() {
                taken.push(Taken {
                    id: r.id.clone(),
                    from: source.dir().to_path_buf(),
                });
            }
        }
        Ok(taken)
    }

    /// Copy the records of every finished run into `dest`: `runs.json`, and per finished run
    /// its `sweep_run.json`, `sweep_done.json` and the study's [`RECORD_FILES`] that exist (no
    /// checkpoints, demos or rollouts). The copy is a sweep folder that [`Plan::open`],
    /// `aggregate` (once every run is in it) and [`Plan::adopt_from`] read; unfinished runs are
    /// left out (they have no marker there). Returns the number of runs exported.
    ///
    /// # Errors
    /// `PlanMismatch` when `dest` holds another sweep's `runs.json`; I/O errors naming the file.
    pub fn export_records(&self, dest: &Path) -> Result<usize> {
        let mpath = dest.join("runs.json");
        if mpath.exists() {
            let old: Manifest = read_json(&mpath)?;
            if old != self.manifest {
                return Err(Error::PlanMismatch {
                    dir: dest.to_path_buf(),
                    what: "the list of runs (exported from another sweep)".into(),
                });
            }
        }
        let mut n = 0;
        for r in self.runs() {
            if !self.is_done(r) {
                continue;
            }
            let (from, to) = (self.run_dir(r), dest.join("runs").join(&r.id));
            std::fs::create_dir_all(&to).map_err(io(&to, "create folder"))?;
            // the marker last: an interrupted export leaves the run unfinished there
            for f in ["sweep_run.json"]
                .into_iter()
                .chain(RECORD_FILES)
                .chain(["sweep_done.json"])
            {
                let src = from.join(f);
                if src.is_file() {
                    let bytes = std::fs::read(&src).map_err(io(&src, "read"))?;
                    study_kit::fs::write_atomic(&to.join(f), &bytes)?;
                }
            }
            n += 1;
        }
        study_kit::fs::write_json_atomic(&mpath, &self.manifest)?;
        Ok(n)
    }

    /// The run's config as written by [`Plan::create`].
    pub fn run_file(&self, run: &Run) -> Result<RunFile> {
        read_json(&self.run_dir(run).join("sweep_run.json"))
    }
}

/// An exclusive advisory lock on a file, held until dropped (released by the OS when the
/// process dies, so a killed run never leaves a stale lock).
#[derive(Debug)]
pub struct Lock {
    _file: File,
}

impl Lock {
    /// Take the lock on `path` (created if needed) or fail at once with `Busy`.
    pub fn try_take(path: &Path) -> Result<Self> {
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io(parent, "create folder"))?;
        }
        let file = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(io(path, "open lock"))?;
        match file.try_lock() {
            Ok(()) => Ok(Self { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(Error::Busy {
                file: path.to_path_buf(),
            }),
            Err(std::fs::TryLockError::Error(e)) => Err(Error::Io {
                file: path.to_path_buf(),
                action: "lock",
                source: e,
            }),
        }
    }
}
