//! The sweep file and its expansion into runs.
//!
//! A sweep file (TOML, or JSON when its name ends in `.json`) names the study, a base
//! configuration (`profile` or `base`), the overrides (`grid`: the cartesian product of the listed
//! values of each path; `list`: explicit override sets; both: every list entry × every grid point)
//! and the `seeds`. Overrides are applied to the base config serialised to JSON, by dotted path
//! (`vae_model.kl_weight`, `protocol.optimisation_trials`; a number indexes an array:
//! `experiments.0`), and the result is deserialised back into the typed config and validated, so
//! a bad entry is a typed error naming it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};

use crate::error::{Error, Result, io};

/// Which study a sweep runs.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum StudyKind {
    /// The GLMM two-block study (`glmm_study::run`).
    Glmm,
    /// The Busch et al. button-press study (`busch_study::run_study`).
    Busch,
}

impl StudyKind {
    /// `"glmm"` or `"busch"`.
    pub fn name(self) -> &'static str {
        match self {
            StudyKind::Glmm => "glmm",
            StudyKind::Busch => "busch",
        }
    }

    /// The config fields the sweep sets itself (the output folder, the progress bars).
    fn reserved(self) -> &'static [&'static str] {
        match self {
            StudyKind::Glmm => &["out_dir", "quiet", "seed"],
            StudyKind::Busch => &["out", "quiet", "seed"],
        }
    }
}

/// The `[slurm]` table: what each array task asks for.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SlurmConfig {
    /// `--cpus-per-task`.
    pub cpus_per_task: u32,
    /// `--mem` (Slurm's syntax: `4G`, `2000M`).
    pub mem: String,
    /// `--time` (Slurm's syntax: `30:00`, `1-00:00:00`).
    pub time: String,
    /// `--partition` (None: the cluster's default).
    pub partition: Option<String>,
}

impl Default for SlurmConfig {
    /// One CPU (candle runs one compute thread per run), 4 GB, one hour.
    fn default() -> Self {
        Self {
            cpus_per_task: 1,
            mem: "4G".into(),
            time: "01:00:00".into(),
            partition: None,
        }
    }
}

/// A sweep file as written.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// `"glmm"` or `"busch"`.
    pub study: StudyKind,
    /// The GLMM profile (`"default"` or `"paper"`); for Busch only `"paper"` (its `Default`).
    /// Exclusive with `base`; neither: GLMM's `default` profile, Busch's `Default`.
    #[serde(default)]
    pub profile: Option<String>,
    /// A study config JSON file (relative to the sweep file), e.g. one written by
    /// `glmm_two_blocks --print-config`.
    #[serde(default)]
    pub base: Option<PathBuf>,
    /// Path → values; the runs are the cartesian product.
    #[serde(default)]
    pub grid: BTreeMap<String, Vec<Value>>,
    /// Explicit override sets (path → value each).
    #[serde(default)]
    pub list: Vec<BTreeMap<String, Value>>,
    /// The seeds of every configuration (the study's master `seed`).
    pub seeds: Vec<u64>,
    /// Resources of a Slurm array task.
    #[serde(default)]
    pub slurm: SlurmConfig,
}

/// One run: a configuration (the overrides) and a seed.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Run {
    /// Position in the manifest (the Slurm array index).
    pub index: usize,
    /// Stable id (from the overrides and the seed, never from a grid position), the folder name
    /// under `runs/`.
    pub id: String,
    /// Id of the configuration: the runs that differ only in seed share it (`base` without overrides).
    pub config_id: String,
    /// The overrides, in path order.
    pub overrides: BTreeMap<String, Value>,
    /// The seed.
    pub seed: u64,
}

/// A parsed sweep file with its base config, ready to expand.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// Where it was read from.
    pub file: PathBuf,
    /// As written.
    pub spec: SweepFile,
    /// The base study config serialised to JSON (its `out`/`out_dir`, `quiet` and `seed` are set per run).
    pub base: Value,
}

/// An expanded run's full study config.
#[derive(Clone, Debug)]
pub enum StudyConfig {
    /// GLMM.
    Glmm(Box<glmm_study::StudyConfig>),
    /// Busch.
    Busch(Box<busch_study::StudyConfig>),
}

impl StudyConfig {
    /// As JSON (what `runs/<id>/config.json` holds).
    pub fn to_value(&self) -> Value {
        match self {
            StudyConfig::Glmm(c) => serde_json::to_value(c.as_ref()),
            StudyConfig::Busch(c) => serde_json::to_value(c.as_ref()),
        }
        .expect("study configs serialise to JSON") // plain data structs: serde_json cannot fail
    }
}

fn parse_err(file: &Path, reason: impl std::fmt::Display) -> Error {
    Error::Parse {
        file: file.to_path_buf(),
        reason: reason.to_string(),
    }
}

impl Sweep {
    /// Read and check a sweep file (and its base config).
    pub fn load(file: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(file).map_err(io(file, "read"))?;
        let spec: SweepFile = if file.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(&text).map_err(|e| parse_err(file, e))?
        } else {
            toml::from_str(&text).map_err(|e| parse_err(file, e))?
        };
        Self::from_spec(file, spec)
    }

    /// Check a parsed sweep file: `file` names it in errors and anchors a relative `base`.
    pub fn from_spec(file: &Path, spec: SweepFile) -> Result<Self> {
        let entry = |entry: &str, reason: String| Error::InvalidEntry {
            file: file.to_path_buf(),
            entry: entry.to_string(),
            reason,
        };
        let base = match (&spec.profile, &spec.base, spec.study) {
            (Some(_), Some(_), _) => {
                return Err(entry(
                    "base",
                    "give either `profile` or `base`, not both".into(),
                ));
            }
            (None, Some(path), study) => {
                let path = file.parent().unwrap_or(Path::new(".")).join(path);
                let text = std::fs::read_to_string(&path).map_err(io(&path, "read base config"))?;
                let v: Value = serde_json::from_str(&text).map_err(|e| parse_err(&path, e))?;
                // Through the typed config, so that unset fields take their defaults and an
                // unknown one is refused here, naming the base file.
                match study {
                    StudyKind::Glmm => serde_json::to_value(
                        serde_json::from_value::<glmm_study::StudyConfig>(v)
                            .map_err(|e| parse_err(&path, e))?,
                    ),
                    StudyKind::Busch => serde_json::to_value(
                        serde_json::from_value::<busch_study::StudyConfig>(v)
                            .map_err(|e| parse_err(&path, e))?,
                    ),
                }
                .map_err(|e| parse_err(&path, e))?
            }
            (profile, None, StudyKind::Glmm) => {
                let p: glmm_study::Profile = profile
                    .as_deref()
                    .unwrap_or("default")
                    .parse()
                    .map_err(|e: glmm_study::Error| entry("profile", e.to_string()))?;
                serde_json::to_value(glmm_study::StudyConfig::for_profile(p))
                    .map_err(|e| parse_err(file, e))?
            }
            (profile, None, StudyKind::Busch) => {
                if let Some(p) = profile.as_deref().filter(|p| *p != "paper") {
                    return Err(entry(
                        "profile",
                        format!(
                            "the Busch study has one profile, \"paper\" (its Default), not {p:?}"
                        ),
                    ));
                }
                serde_json::to_value(busch_study::StudyConfig::default())
                    .map_err(|e| parse_err(file, e))?
            }
        };
        if spec.seeds.is_empty() {
            return Err(entry("seeds", "is empty: give at least one seed".into()));
        }
        let mut seen = std::collections::BTreeSet::new();
        for s in &spec.seeds {
            if !seen.insert(*s) {
                return Err(entry("seeds", format!("seed {s} is listed twice")));
            }
        }
        // Bounded expansion: the product of the axes is checked before anything is allocated.
        let n_runs = spec
            .grid
            .values()
            .try_fold(spec.list.len().max(1), |n, v| n.checked_mul(v.len().max(1)))
            .and_then(|n| n.checked_mul(spec.seeds.len()));
        match n_runs {
            Some(n) if n <= MAX_RUNS => {}
            _ => {
                return Err(entry(
                    "grid",
                    format!(
                        "expands to {} runs (list × grid × seeds), more than the limit {MAX_RUNS}",
                        n_runs.map_or("more than usize::MAX".to_string(), |n| n.to_string())
                    ),
                ));
            }
        }
        let sweep = Self {
            file: file.to_path_buf(),
            spec,
            base,
        };
        let reserved = sweep.spec.study.reserved();
        let check_path = |entry: &str, path: &str| -> Result<()> {
            if reserved.contains(&path) {
                return Err(Error::InvalidEntry {
                    file: file.to_path_buf(),
                    entry: entry.to_string(),
                    reason: format!(
                        "`{path}` is set by the sweep (seeds come from `seeds`, the output folder is runs/<id>/)"
                    ),
                });
            }
            let mut probe = sweep.base.clone();
            let omitted = omitted_fields(sweep.spec.study);
            set_path(&mut probe, path, Value::Null, &omitted).map_err(|(missing, parent)| {
                Error::UnknownPath {
                    file: file.to_path_buf(),
                    entry: entry.to_string(),
                    study: sweep.spec.study.name(),
                    missing,
                    parent,
                }
            })
        };
        for (path, values) in &sweep.spec.grid {
            let e = format!("grid.{path:?}");
            if values.is_empty() {
                return Err(entry(&e, "is empty: give at least one value".into()));
            }
            check_path(&e, path)?;
        }
        for (i, set) in sweep.spec.list.iter().enumerate() {
            if set.is_empty() {
                return Err(entry(
                    &format!("list[{i}]"),
                    "is empty: give at least one path = value".into(),
                ));
            }
            for path in set.keys() {
                let e = format!("list[{i}].{path:?}");
                check_path(&e, path)?;
                if sweep.spec.grid.contains_key(path) {
                    return Err(entry(&e, format!("`{path}` is also a grid axis")));
                }
            }
        }
        Ok(sweep)
    }

    /// The override sets, list entries × grid points, in a stable order (list order, then the
    /// grid's paths sorted with their values in the order written). Each comes with the entry that
    /// produced it (for error messages).
    pub fn configurations(&self) -> Vec<(String, BTreeMap<String, Value>)> {
        let mut grid: Vec<(String, BTreeMap<String, Value>)> =
            vec![(String::new(), BTreeMap::new())];
        for (path, values) in &self.spec.grid {
            let mut next = Vec::with_capacity(grid.len() * values.len());
            for (name, set) in &grid {
                for v in values {
                    let mut s = set.clone();
                    s.insert(path.clone(), v.clone());
                    let name = format!(
                        "{name}{}grid.{path:?}={}",
                        if name.is_empty() { "" } else { ", " },
                        v
                    );
                    next.push((name, s));
                }
            }
            grid = next;
        }
        if self.spec.list.is_empty() {
            return grid;
        }
        let mut out = Vec::new();
        for (i, set) in self.spec.list.iter().enumerate() {
            for (gname, g) in &grid {
                let mut s = set.clone();
                s.extend(g.iter().map(|(k, v)| (k.clone(), v.clone())));
                let name = if gname.is_empty() {
                    format!("list[{i}]")
                } else {
                    format!("list[{i}], {gname}")
                };
                out.push((name, s));
            }
        }
        out
    }

    /// Every run, configuration-major (seeds inner), with each run's full typed config whose
    /// output folder is `sweep_dir/runs/<id>/`.
    ///
    /// # Errors
    /// An override value that does not deserialise into the typed config or fails its
    /// `validate()` (`BadValue`, naming the entry); two list entries that give the same
    /// configuration (`InvalidEntry`).
    pub fn expand(&self, sweep_dir: &Path) -> Result<Vec<(Run, StudyConfig)>> {
        let mut runs = Vec::new();
        let mut ids = BTreeMap::new();
        for (entry, overrides) in self.configurations() {
            let config_id = config_id(&overrides);
            if let Some(prev) = ids.insert(config_id.clone(), entry.clone()) {
                return Err(Error::InvalidEntry {
                    file: self.file.clone(),
                    entry,
                    reason: format!("gives the same configuration as {prev} ({config_id})"),
                });
            }
            for &seed in &self.spec.seeds {
                let id = run_id(&overrides, seed);
                let out = sweep_dir.join("runs").join(&id);
                let mut v = self.base.clone();
                let omitted = omitted_fields(self.spec.study);
                for (path, value) in &overrides {
                    // checked in `from_spec`
                    set_path(&mut v, path, value.clone(), &omitted).map_err(
                        |(missing, parent)| Error::UnknownPath {
                            file: self.file.clone(),
                            entry: entry.clone(),
                            study: self.spec.study.name(),
                            missing,
                            parent,
                        },
                    )?;
                }
                let bad = |reason: String| Error::BadValue {
                    file: self.file.clone(),
                    entry: entry.clone(),
                    run: id.clone(),
                    study: self.spec.study.name(),
                    reason,
                };
                v["seed"] = Value::from(seed);
                v["quiet"] = Value::Bool(true);
                let out_json = Value::String(out.to_string_lossy().into_owned());
                let cfg = match self.spec.study {
                    StudyKind::Glmm => {
                        v["out_dir"] = out_json;
                        let mut c: glmm_study::StudyConfig =
                            serde_json::from_value(v).map_err(|e| bad(e.to_string()))?;
                        // `goals = N` alone gives the pre-registered N-cube scene.
                        c.resolve_goals().map_err(|e| bad(e.to_string()))?;
                        c.validate().map_err(|e| bad(e.to_string()))?;
                        StudyConfig::Glmm(Box::new(c))
                    }
                    StudyKind::Busch => {
                        v["out"] = out_json;
                        let c: busch_study::StudyConfig =
                            serde_json::from_value(v).map_err(|e| bad(e.to_string()))?;
                        c.validate().map_err(|e| bad(e.to_string()))?;
                        StudyConfig::Busch(Box::new(c))
                    }
                };
                runs.push((
                    Run {
                        index: runs.len(),
                        id,
                        config_id: config_id.clone(),
                        overrides: overrides.clone(),
                        seed,
                    },
                    cfg,
                ));
            }
        }
        Ok(runs)
    }
}

/// The top-level fields a study omits from its config's JSON at their default, with the value a
/// path into them starts from (GLMM: [`glmm_study::omitted_when_default`]).
fn omitted_fields(study: StudyKind) -> Vec<(&'static str, Value)> {
    match study {
        StudyKind::Glmm => glmm_study::omitted_when_default(),
        StudyKind::Busch => Vec::new(),
    }
}

/// Replace the value at a dotted `path` of `root`; a top-level field of `omitted` that `root`
/// lacks is first inserted with its default. An error gives the first missing segment and the
/// part of the path before it.
fn set_path(
    root: &mut Value,
    path: &str,
    value: Value,
    omitted: &[(&str, Value)],
) -> std::result::Result<(), (String, String)> {
    let mut cur = root;
    let mut done: Vec<&str> = Vec::new();
    for seg in path.split('.') {
        if done.is_empty()
            && let Value::Object(m) = &mut *cur
            && !m.contains_key(seg)
            && let Some((_, default)) = omitted.iter().find(|(k, _)| *k == seg)
        {
            m.insert(seg.to_string(), default.clone());
        }
        let next = match cur {
            Value::Object(m) => m.get_mut(seg),
            Value::Array(a) => seg.parse::<usize>().ok().and_then(|i| a.get_mut(i)),
            _ => None,
        };
        match next {
            Some(n) => cur = n,
            None => return Err((seg.to_string(), done.join("."))),
        }
        done.push(seg);
    }
    *cur = value;
    Ok(())
}

/// The most runs a sweep file may expand to (a Slurm array is usually limited to 1001 tasks by
/// `MaxArraySize`; larger sweeps need several arrays, which [`crate::slurm::submit`] does not split).
pub const MAX_RUNS: usize = 100_000;

/// The longest readable id before a hash is appended.
const MAX_READABLE: usize = 80;

fn readable(overrides: &BTreeMap<String, Value>) -> String {
    overrides
        .iter()
        .map(|(k, v)| {
            let v = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            format!("{k}={v}")
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// A readable slug, with `-<8 hex digits of SHA-256>` of the exact text appended when the text
/// had characters outside `[A-Za-z0-9._=,+-]` (replaced by `_`) or was too long, so that two
/// different texts never share a slug.
fn slug(text: &str) -> String {
    let clean: String = text
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=,+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if clean == text && clean.len() <= MAX_READABLE && !clean.starts_with('.') {
        return clean;
    }
    let hash = Sha256::digest(text.as_bytes());
    let hex: String = hash[..4].iter().map(|b| format!("{b:02x}")).collect();
    let head: String = clean.chars().take(MAX_READABLE).collect();
    format!("{}-{hex}", head.trim_start_matches('.'))
}

/// The id of a configuration: its overrides as `path=value,…` (`base` without overrides).
pub fn config_id(overrides: &BTreeMap<String, Value>) -> String {
    if overrides.is_empty() {
        "base".into()
    } else {
        slug(&readable(overrides))
    }
}

/// The id of a run: `path=value,…,seed=S` (`seed=S` without overrides).
pub fn run_id(overrides: &BTreeMap<String, Value>, seed: u64) -> String {
    let r = readable(overrides);
    if r.is_empty() {
        format!("seed={seed}")
    } else {
        slug(&format!("{r},seed={seed}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn sweep(text: &str) -> Result<Sweep> {
        let spec: SweepFile =
            toml::from_str(text).map_err(|e| parse_err(Path::new("t.toml"), e))?;
        Sweep::from_spec(Path::new("t.toml"), spec)
    }

    #[test]
    fn grid_expands_to_the_cartesian_product_with_stable_ids() {
        let s = sweep(
            r#"
            study = "glmm"
            seeds = [0, 3]
            [grid]
            "vae_model.kl_weight" = [0.01, 0.001]
            n_proposals = [8, 16, 32]
            "#,
        )
        .unwrap();
        let runs = s.expand(Path::new("/s")).unwrap();
        assert_eq!(runs.len(), 2 * 3 * 2);
        let ids: Vec<&str> = runs.iter().map(|(r, _)| r.id.as_str()).collect();
        assert_eq!(ids[0], "n_proposals=8,vae_model.kl_weight=0.01,seed=0");
        assert_eq!(ids[1], "n_proposals=8,vae_model.kl_weight=0.01,seed=3");
        assert_eq!(ids[11], "n_proposals=32,vae_model.kl_weight=0.001,seed=3");
        assert_eq!(
            runs[2].0.config_id,
            "n_proposals=8,vae_model.kl_weight=0.001"
        );
        for (i, (r, _)) in runs.iter().enumerate() {
            assert_eq!(r.index, i);
        }
        let set: std::collections::BTreeSet<_> = ids.iter().collect();
        assert_eq!(set.len(), ids.len(), "ids are unique");
        match &runs[5].1 {
            StudyConfig::Glmm(c) => {
                assert_eq!(c.n_proposals, 16);
                assert_eq!(c.vae_model.kl_weight, 0.01);
                assert_eq!(c.seed, 3);
                assert!(c.quiet);
                assert_eq!(c.out_dir, Path::new("/s/runs").join(&runs[5].0.id));
                // the rest is the default profile's
                assert_eq!(c.vae.train.n_epochs, 200);
            }
            other => panic!("{other:?}"),
        }
        // Adding a value to an axis does not change the other runs' ids (no grid positions).
        let s2 = sweep(
            r#"
            study = "glmm"
            seeds = [0, 3]
            [grid]
            "vae_model.kl_weight" = [0.1, 0.01, 0.001]
            n_proposals = [8, 16, 32]
            "#,
        )
        .unwrap();
        let ids2: Vec<String> = s2
            .expand(Path::new("/s"))
            .unwrap()
            .into_iter()
            .map(|(r, _)| r.id)
            .collect();
        for id in ids {
            assert!(ids2.iter().any(|i| i == id), "{id}");
        }
    }

    #[test]
    fn fields_omitted_at_their_default_can_be_swept() {
        // `other_proposal_counts` and `diffusion` are absent from the default profile's JSON
        // (old folders keep their fingerprint); a path into them starts from their default.
        let s = sweep(
            r#"
            study = "glmm"
            seeds = [0]
            list = [
              { other_proposal_counts = [8, 256] },
              { "diffusion.best_of_n" = 16 },
            ]
            "#,
        )
        .unwrap();
        let runs = s.expand(Path::new("/s")).unwrap();
        let StudyConfig::Glmm(a) = &runs[0].1 else {
            panic!()
        };
        assert_eq!(a.other_proposal_counts, [8, 256]);
        assert!(a.diffusion.is_none());
        let StudyConfig::Glmm(b) = &runs[1].1 else {
            panic!()
        };
        let d = b.diffusion.as_ref().unwrap();
        assert_eq!(d.best_of_n, 16);
        assert_eq!(
            d.classifier_weights,
            glmm_study::DiffusionStudyConfig::default().classifier_weights
        );
        // a typo inside one is still named
        let e = sweep(
            r#"
            study = "glmm"
            seeds = [0]
            [grid]
            "diffusion.best_of_nn" = [16]
            "#,
        )
        .unwrap_err();
        assert!(
            matches!(&e, Error::UnknownPath { missing, parent, .. }
                if missing == "best_of_nn" && parent == "diffusion"),
            "{e}"
        );
    }

    #[test]
    fn list_entries_times_grid_and_no_overrides() {
        let s = sweep(
            r#"
            study = "busch"
            seeds = [1]
            list = [{ observers_ab = 2 }, { observers_ab = 3, "protocol.gamma" = 10.0 }]
            [grid]
            threads = [1, 2]
            "#,
        );
        // Eq. 1's γ lives in `protocol.cost`, not in `protocol`
        let e = s.unwrap_err();
        assert!(
            matches!(&e, Error::UnknownPath { entry, missing, parent, .. }
                if entry == "list[1].\"protocol.gamma\"" && missing == "gamma" && parent == "protocol"),
            "{e}"
        );
        let s = sweep(
            r#"
            study = "busch"
            seeds = [1]
            list = [{ observers_ab = 2 }, { observers_ab = 3, d_sequences = 2 }]
            [grid]
            threads = [1, 2]
            "#,
        )
        .unwrap();
        let runs = s.expand(Path::new("/s")).unwrap();
        let ids: Vec<&str> = runs.iter().map(|(r, _)| r.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "observers_ab=2,threads=1,seed=1",
                "observers_ab=2,threads=2,seed=1",
                "d_sequences=2,observers_ab=3,threads=1,seed=1",
                "d_sequences=2,observers_ab=3,threads=2,seed=1"
            ]
        );
        let s = sweep("study = \"glmm\"\nseeds = [4, 5]\nprofile = \"paper\"").unwrap();
        let runs = s.expand(Path::new("/s")).unwrap();
        assert_eq!(runs[0].0.id, "seed=4");
        assert_eq!(runs[0].0.config_id, "base");
        match &runs[1].1 {
            StudyConfig::Glmm(c) => assert_eq!(c.vae.train.n_epochs, 2000, "paper profile"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn long_or_unusual_values_get_a_hash() {
        let mut o = BTreeMap::new();
        o.insert("demos_path".to_string(), json!("/data/my demos.hdf5"));
        let id = run_id(&o, 1);
        assert!(
            id.starts_with("demos_path=_data_my_demos.hdf5,seed=1-"),
            "{id}"
        );
        assert_eq!(id.len(), "demos_path=_data_my_demos.hdf5,seed=1-".len() + 8);
        let mut o2 = BTreeMap::new();
        o2.insert("demos_path".to_string(), json!("/data/my_demos.hdf5"));
        assert_ne!(run_id(&o2, 1), id, "different texts, different ids");
        let mut long = BTreeMap::new();
        long.insert(
            "experiments".to_string(),
            json!(["A", "B", "C", "D", "A", "B", "C", "D", "A", "B", "C", "D"]),
        );
        let id = run_id(&long, 0);
        assert!(id.len() <= MAX_READABLE + 9, "{id}");
        assert_eq!(id, run_id(&long, 0), "stable");
    }

    #[test]
    fn bad_sweep_files_are_typed_errors_naming_the_entry() {
        // unknown field in the sweep file
        let e = sweep("study = \"glmm\"\nseeds = [0]\nsede = 3").unwrap_err();
        assert!(
            matches!(&e, Error::Parse { reason, .. } if reason.contains("sede")),
            "{e}"
        );
        // unknown field in [slurm]
        let e = sweep("study = \"glmm\"\nseeds = [0]\n[slurm]\ncpus = 2").unwrap_err();
        assert!(
            matches!(&e, Error::Parse { reason, .. } if reason.contains("cpus")),
            "{e}"
        );
        // unknown study
        let e = sweep("study = \"glm\"\nseeds = [0]").unwrap_err();
        assert!(
            matches!(&e, Error::Parse { reason, .. } if reason.contains("glm")),
            "{e}"
        );
        // empty grid axis
        let e = sweep("study = \"glmm\"\nseeds = [0]\n[grid]\nn_proposals = []").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "grid.\"n_proposals\""),
            "{e}"
        );
        // empty list entry, empty seeds, duplicate seeds
        let e = sweep("study = \"glmm\"\nseeds = [0]\nlist = [{}]").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "list[0]"),
            "{e}"
        );
        let e = sweep("study = \"glmm\"\nseeds = []").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "seeds"),
            "{e}"
        );
        let e = sweep("study = \"glmm\"\nseeds = [1, 1]").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "seeds"),
            "{e}"
        );
        // a path that names no config field
        let e = sweep("study = \"glmm\"\nseeds = [0]\n[grid]\n\"vae_model.kl_wieght\" = [1.0]")
            .unwrap_err();
        match &e {
            Error::UnknownPath {
                entry,
                missing,
                parent,
                ..
            } => {
                assert_eq!(entry, "grid.\"vae_model.kl_wieght\"");
                assert_eq!(missing, "kl_wieght");
                assert_eq!(parent, "vae_model");
            }
            other => panic!("{other}"),
        }
        let e = sweep(
            "study = \"busch\"\nseeds = [0]\nlist = [{ observers_ab = 2 }, { \"world.nope\" = 1 }]",
        )
        .unwrap_err();
        assert!(
            matches!(&e, Error::UnknownPath { entry, .. } if entry == "list[1].\"world.nope\""),
            "{e}"
        );
        // a value of the wrong type
        let s =
            sweep("study = \"glmm\"\nseeds = [0]\n[grid]\nn_proposals = [8, \"many\"]").unwrap();
        let e = s.expand(Path::new("/s")).unwrap_err();
        match &e {
            Error::BadValue {
                entry, run, reason, ..
            } => {
                assert_eq!(entry, "grid.\"n_proposals\"=\"many\"");
                assert_eq!(run, "n_proposals=many,seed=0");
                assert!(reason.contains("invalid type"), "{reason}");
            }
            other => panic!("{other}"),
        }
        // a value the config's validate() refuses, named by the config's field
        let s = sweep("study = \"glmm\"\nseeds = [0]\n[grid]\nn_rollouts = [0]").unwrap();
        let e = s.expand(Path::new("/s")).unwrap_err();
        assert!(
            matches!(&e, Error::BadValue { reason, .. } if reason.contains("n_rollouts")),
            "{e}"
        );
        // fields the sweep sets itself
        let e = sweep("study = \"glmm\"\nseeds = [0]\n[grid]\nseed = [1, 2]").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "grid.\"seed\""),
            "{e}"
        );
        let e = sweep("study = \"busch\"\nseeds = [0]\nlist = [{ out = \"x\" }]").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "list[0].\"out\""),
            "{e}"
        );
        // a grid that expands past the limit is refused before it is expanded
        let axes: String = (0..8)
            .map(|i| {
                format!("\"vae_model.prior.n_modes\" = [{}]\n", ["1"; 10].join(", "))
                    .replace("n_modes\"", &format!("n_modes{i}\""))
            })
            .collect();
        let e = sweep(&format!("study = \"glmm\"\nseeds = [0]\n[grid]\n{axes}")).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, reason, .. } if entry == "grid" && reason.contains("100000000 runs")),
            "{e}"
        );
        // profile and base together; a profile that does not exist
        let e = sweep("study = \"glmm\"\nseeds = [0]\nprofile = \"paper\"\nbase = \"b.json\"")
            .unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "base"),
            "{e}"
        );
        let e = sweep("study = \"glmm\"\nseeds = [0]\nprofile = \"fast\"").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "profile"),
            "{e}"
        );
        // the same key in a list entry and the grid; two list entries giving one configuration
        let e = sweep("study = \"glmm\"\nseeds = [0]\nlist = [{ n_proposals = 2 }]\n[grid]\nn_proposals = [4]").unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "list[0].\"n_proposals\""),
            "{e}"
        );
        let s = sweep(
            "study = \"glmm\"\nseeds = [0]\nlist = [{ n_proposals = 2 }, { n_proposals = 2 }]",
        )
        .unwrap();
        let e = s.expand(Path::new("/s")).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidEntry { entry, .. } if entry == "list[1]"),
            "{e}"
        );
    }

    #[test]
    fn base_file_is_read_relative_to_the_sweep_file_and_checked() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("base.json"),
            r#"{"n_rollouts": 6, "profile": "default"}"#,
        )
        .unwrap();
        std::fs::write(
            dir.path().join("s.toml"),
            "study = \"glmm\"\nseeds = [0]\nbase = \"base.json\"",
        )
        .unwrap();
        let s = Sweep::load(&dir.path().join("s.toml")).unwrap();
        match &s.expand(dir.path()).unwrap()[0].1 {
            StudyConfig::Glmm(c) => assert_eq!(c.n_rollouts, 6),
            other => panic!("{other:?}"),
        }
        std::fs::write(dir.path().join("base.json"), r#"{"n_rolouts": 6}"#).unwrap();
        let e = Sweep::load(&dir.path().join("s.toml")).unwrap_err();
        assert!(
            matches!(&e, Error::Parse { file, reason } if file.ends_with("base.json") && reason.contains("n_rolouts")),
            "{e}"
        );
        // JSON sweep files too
        std::fs::write(
            dir.path().join("s.json"),
            r#"{"study": "busch", "seeds": [0], "grid": {"observers_ab": [2]}}"#,
        )
        .unwrap();
        assert_eq!(
            Sweep::load(&dir.path().join("s.json"))
                .unwrap()
                .expand(dir.path())
                .unwrap()
                .len(),
            1
        );
        let e = Sweep::load(&dir.path().join("missing.toml")).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e}");
    }
}
